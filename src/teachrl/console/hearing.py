"""Speech at the console: push-to-talk PCM and uploaded WAV files through the recognizer.

Push-to-talk sends 16 kHz 16-bit mono PCM over the websocket; when the key is released the
stretch is cut into utterances by pocketsphinx's Endpointer and each is recognized, as
``teachrl hear --raw`` does with a stream (:func:`teachrl.speech.microphone.segment_utterances`),
with the same speaker adaptation and ``--speaker`` profile. One recognizer serves every tab (a
person's voice is adapted to across their utterances), behind a lock.
"""

from __future__ import annotations

import tempfile
import threading
from pathlib import Path
from typing import Any

from teachrl.errors import UserError

PTT_RATE = 16000
"""The sample rate of push-to-talk audio (the recognizer's own)."""
MAX_SECONDS = 15.0
"""The longest push-to-talk stretch or uploaded recording."""
MAX_WAV_BYTES = 4 * 1024 * 1024
"""The largest WAV upload accepted (bytes)."""


class ConsoleHearing:
    """The recognizer behind the console's microphone and ``POST /api/audio``.

    Args:
        vocabulary: the vocabulary file (None: the shipped one).
        speaker: a speaker profile to start adapted from and keep up to date.
        min_confidence: reject results below this (None: the recognizer's default).
        max_seconds: the longest audio accepted.
        phrase_confidence: the recognizer's ``keyword_phrase_confidence`` (None: off).
    """

    def __init__(
        self,
        vocabulary: Path | None = None,
        speaker: Path | None = None,
        min_confidence: float | None = None,
        max_seconds: float = MAX_SECONDS,
        phrase_confidence: float | None = None,
    ) -> None:
        self.vocabulary = vocabulary
        self.speaker = speaker
        self.min_confidence = min_confidence
        self.max_seconds = max_seconds
        self.phrase_confidence = phrase_confidence
        self._recognizer: Any = None
        self._lock = threading.Lock()

    @property
    def max_pcm_bytes(self) -> int:
        """The most push-to-talk bytes accepted in one stretch."""
        return int(self.max_seconds * PTT_RATE) * 2

    def recognizer(self) -> Any:
        """The recognizer, built on first use (the ``speech`` extra)."""
        if self._recognizer is None:
            from teachrl.speech.recognizer import make_recognizer

            self._recognizer = make_recognizer(
                self.vocabulary,
                self.min_confidence,
                adapt=True,
                speaker=self.speaker,
                phrase_confidence=self.phrase_confidence,
            )
        return self._recognizer

    def hear_pcm(self, pcm: bytes, rate: int = PTT_RATE) -> list[Any]:
        """The recognitions of a push-to-talk stretch (one per utterance found in it).

        Raises:
            UserError: too long, or not whole 16-bit samples.
        """
        if len(pcm) % 2:
            raise UserError("push-to-talk audio must be whole 16-bit samples")
        if len(pcm) > int(self.max_seconds * rate) * 2:
            raise UserError(f"push-to-talk audio is limited to {self.max_seconds:g} s")
        if not pcm:
            return []
        from teachrl.speech.microphone import segment_utterances

        with self._lock:
            recognizer = self.recognizer()
            utterances = list(segment_utterances([pcm], rate)) or [pcm]
            return [recognizer.recognize_pcm(u, rate) for u in utterances]

    def hear_wav(self, data: bytes) -> Any:
        """The recognition of an uploaded WAV recording (what ``teachrl hear --json`` gives).

        Raises:
            UserError: too large, too long, or not a readable PCM WAV file.
        """
        if len(data) > MAX_WAV_BYTES:
            raise UserError(f"a recording is limited to {MAX_WAV_BYTES // 1024} KiB")
        if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
            raise UserError("the body is not a WAV file (RIFF/WAVE header)")
        from teachrl.speech.audio import read_wav

        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "upload.wav"
            path.write_bytes(data)
            try:
                audio = read_wav(path)
            except UserError as exc:  # the person sent a recording, not a file of ours
                raise UserError(str(exc).replace(str(path), "the recording")) from None
        if len(audio.samples) > self.max_seconds * audio.rate:
            raise UserError(f"a recording is limited to {self.max_seconds:g} s")
        with self._lock:
            # A long one is cut into utterances as `teachrl hear` cuts it (decoded whole, seven
            # phrases gave one empty result); it must hold one, since one is applied.
            heard = [r for _, r in self.recognizer().recognize_recording(audio)]
            if not heard:  # no speech found in it: what the whole says (nothing accepted)
                heard = [self.recognizer().recognize(audio.samples, audio.rate)]
        said = [r for r in heard if r.text is not None or r.best]
        if len(said) > 1:
            raise UserError(
                f"the recording holds {len(said)} utterances; send one at a time "
                "(teachrl hear FILE.wav hears each of a long recording)"
            )
        return said[0] if said else heard[0]
