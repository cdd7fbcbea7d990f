"""A speech channel for the simulated teacher: speak a phrase with espeak-ng, recognize it.

Experiments then run on real recognition errors (wrong phrases, rejections) instead of a modelled
error rate. Results are cached per (phrase, voice, speed, noise), since espeak-ng and the decoder
are deterministic for a given input.
"""

from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass, field

import numpy as np

from teachrl.core.vocabulary import Meaning, Vocabulary
from teachrl.speech.corpus import add_noise, synthesize
from teachrl.speech.recognizer import Recognizer, RecognizerConfig


@dataclass(frozen=True)
class Heard:
    """What the robot heard when the teacher said a phrase.

    Attributes:
        text: the accepted vocabulary phrase, or None when the recognizer rejected the utterance.
        meaning: its meaning, or None.
        confidence: calibrated 0..1 confidence.
        intensity: reward scale from loudness and speaking rate.
        voice: the espeak-ng voice that spoke.
        speed: its words per minute.
    """

    text: str | None
    meaning: Meaning | None
    confidence: float
    intensity: float
    voice: str
    speed: int


@dataclass(frozen=True)
class ChannelConfig:
    """Which synthetic speakers the channel uses and how noisy the room is."""

    voices: tuple[str, ...] = ("en-us", "en-gb", "en-us+f2", "en-gb+m7", "en+f4")
    """espeak-ng voices, one drawn at random per utterance."""
    speeds: tuple[int, ...] = (130, 160, 190)
    """Speaking rates in words per minute, one drawn at random per utterance."""
    snrs: tuple[float | None, ...] = (None,)
    """Signal-to-noise ratios in dB (None: clean), one drawn at random per utterance."""
    recognizer: RecognizerConfig = field(default_factory=lambda: RecognizerConfig(adaptation=None))
    """The recognizer settings; no speaker adaptation by default, since the channel draws a
    voice per utterance (and caches what each voice was heard as)."""

    def __post_init__(self) -> None:
        if not self.voices or not self.speeds or not self.snrs:
            raise ValueError("voices, speeds and snrs must each list at least one value")
        if any(s < 80 or s > 450 for s in self.speeds):
            raise ValueError("espeak-ng speeds must be within 80..450 words per minute")


class SpeechChannel:
    """Speak through espeak-ng and recognize with pocketsphinx; thread-safe, cached.

    Args:
        vocabulary: what the recognizer listens for.
        config: voices, speeds, noise and recognizer settings.
    """

    def __init__(self, vocabulary: Vocabulary, config: ChannelConfig | None = None) -> None:
        self.config = config or ChannelConfig()
        self.recognizer = Recognizer(vocabulary, self.config.recognizer)
        self._cache: dict[tuple[str, str, int, float | None], Heard] = {}
        self._lock = threading.Lock()

    def transmit(self, phrase: str, rng: np.random.Generator) -> Heard:
        """Say ``phrase`` with a random voice, speed and noise level and return what was heard."""
        cfg = self.config
        voice = cfg.voices[int(rng.integers(len(cfg.voices)))]
        speed = cfg.speeds[int(rng.integers(len(cfg.speeds)))]
        snr = cfg.snrs[int(rng.integers(len(cfg.snrs)))]
        return self.hear(phrase, voice, speed, snr)

    def hear(self, phrase: str, voice: str, speed: int, snr: float | None = None) -> Heard:
        """What is heard when ``voice`` says ``phrase`` at ``speed`` (cached)."""
        key = (phrase, voice, speed, snr)
        with self._lock:
            if key in self._cache:
                return self._cache[key]
        audio = synthesize(phrase, voice, speed)
        samples = audio.samples
        if snr is not None:
            # Noise seeded by the key, so the cached result is what a fresh run would give.
            seed = int.from_bytes(hashlib.sha256(repr(key).encode()).digest()[:8], "little")
            samples = add_noise(samples, snr, np.random.default_rng(seed))
        result = self.recognizer.recognize(samples, audio.rate)
        heard = Heard(
            result.text, result.meaning, result.confidence, result.intensity, voice, speed
        )
        with self._lock:
            self._cache[key] = heard
        return heard

    @property
    def cache_size(self) -> int:
        """How many distinct utterances have been synthesized and recognized."""
        return len(self._cache)
