"""A speech channel for the simulated teacher: a phrase said by a real person or espeak-ng,
recognized.

Experiments then run on real recognition errors (wrong phrases, rejections) instead of a modelled
error rate. Where the real recordings (``speech.real``, ``shared/speech-real``) have the phrase,
it is a held-out speaker's clip, so the error is the recognizer's real error on people; elsewhere
(the qualifiers, grab/release/undo, which no one recorded) an espeak-ng voice says it. Results
are cached per (phrase, voice, speed, noise) or per clip, since the decoder is deterministic for
a given input.
"""

from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from teachrl.core.vocabulary import Meaning, Vocabulary
from teachrl.speech.corpus import add_noise, synthesize
from teachrl.speech.real import RealClip, default_root, load_real, select
from teachrl.speech.recognizer import Recognizer, RecognizerConfig


@dataclass(frozen=True)
class Heard:
    """What the robot heard when the teacher said a phrase.

    Attributes:
        text: the accepted vocabulary phrase, or None when the recognizer rejected the utterance.
        meaning: its meaning, or None.
        confidence: calibrated 0..1 confidence.
        intensity: reward scale from loudness and speaking rate.
        voice: the espeak-ng voice that spoke, or ``real:<speaker>`` for a real recording.
        speed: its words per minute (0 for a real recording).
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
    real_voices: bool = True
    """Say a phrase with a real held-out speaker's recording where the real set has one."""
    real_root: Path | None = None
    """The ``speech-real`` directory; None finds ``shared/speech-real`` beside the working
    directory (``speech.real.default_root``), and without one every phrase is synthesized."""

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
        self.real = self._real_clips(vocabulary) if self.config.real_voices else {}
        """The held-out speakers' recordings of each phrase that has some."""

    def _real_clips(self, vocabulary: Vocabulary) -> dict[str, list[RealClip]]:
        root = self.config.real_root or default_root()
        if root is None or not (root / "index.tsv").is_file():
            return {}
        clips: dict[str, list[RealClip]] = {}
        for clip in select(load_real(root), "held-out", vocabulary.phrases, inside=True):
            clips.setdefault(clip.text, []).append(clip)
        return clips

    def transmit(self, phrase: str, rng: np.random.Generator) -> Heard:
        """Say ``phrase`` with a real held-out speaker's recording where there is one, else a
        random espeak-ng voice, speed and noise level; return what was heard."""
        if phrase in self.real:
            return self.hear_real(self.real[phrase][int(rng.integers(len(self.real[phrase])))])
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

    def hear_real(self, clip: RealClip) -> Heard:
        """What is heard from a real recording (cached)."""
        key = (clip.text, f"real:{clip.speaker}:{clip.path.name}", 0, None)
        with self._lock:
            if key in self._cache:
                return self._cache[key]
        result = self.recognizer.recognize_file(clip.path)
        heard = Heard(
            result.text,
            result.meaning,
            result.confidence,
            result.intensity,
            f"real:{clip.speaker}",
            0,
        )
        with self._lock:
            self._cache[key] = heard
        return heard

    @property
    def cache_size(self) -> int:
        """How many distinct utterances have been synthesized and recognized."""
        return len(self._cache)
