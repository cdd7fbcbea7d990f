"""Synthesized speech corpora (espeak-ng, optional noise) for tests, tuning and benchmarks.

The tuning voices and the held-out voices are disjoint on purpose: accuracy is reported on voices
the decoder settings were never tuned on. flite's voices, another synthesizer, tune nothing.
"""

from __future__ import annotations

import functools
import shutil
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teachrl.errors import UserError
from teachrl.speech.audio import (
    MODEL_RATE,
    Audio,
    float_to_pcm16,
    read_wav,
    resample,
    write_wav,
)
from teachrl.speech.loudness import loudness_dbfs

#: Voices the recognizer settings were tuned on: the first six for the decoder settings and the
#: phone-loop costs, all eleven for the accent variants and the n-best rescorer. They are
#: accent-disjoint from HELD_OUT_VOICES: no tuning voice shares an espeak-ng base voice (its
#: pronunciation rules) with a held-out one. en-gb, en (the same gmw/en file as en-gb),
#: en-gb-scotland, en-029 and en-us-nyc are held-out accents, so none of their variants tunes
#: anything; an earlier set of 18 voices included en-029+f2, en-029+m6, en-gb-scotland+f3,
#: en-gb-scotland+m1, en-us-nyc+m6, en-gb+m3 and en-gb+f5, which leaked those accents.
TUNING_VOICES = (
    "en-us",
    "en-us+m3",
    "en-us+f2",
    "en-gb-x-rp",
    "en-gb-x-gbcwmd+m4",
    "en-us+f5",
    "en-gb-x-gbclan",
    "en-gb-x-gbclan+f3",
    "en-gb-x-gbclan+m5",
    "en-us+klatt",
    "en-gb-x-rp+f1",
)
#: Speaking rates (words per minute) of the tuning corpus.
TUNING_SPEEDS = (130, 160, 190)
#: The espeak-ng base voices of the held-out voices (``en`` is gmw/en, the same file as en-gb):
#: no tuning voice may use one of them.
HELD_OUT_BASES = ("en-gb", "en", "en-gb-scotland", "en-029", "en-us-nyc")
#: Voices never used for tuning: what accuracy is reported on.
HELD_OUT_VOICES = ("en-gb", "en-gb+m7", "en+f4", "en-gb-scotland", "en-029+m2", "en-us-nyc+f1")
#: Speaking rates (words per minute) of the held-out corpus.
HELD_OUT_SPEEDS = (120, 150, 180)
#: Voices of another synthesizer, flite: CMU's diphone voice kal at 8 kHz, and the Arctic voices
#: awb, rms and slt. awb and rms train the keyword classifier (``benchmarks/train_keywords.py``);
#: kal and slt choose nothing: what does not carry over from the training voices shows on them.
FLITE_TUNING_VOICES = ("flite:awb", "flite:rms")
FLITE_HELD_OUT_VOICES = ("flite:kal", "flite:slt")
FLITE_RATE = 160
"""Words per minute flite speaks at its own pace (about; its voices differ)."""


def espeak_available() -> bool:
    """Whether the espeak-ng program is installed."""
    return shutil.which("espeak-ng") is not None


def synthesize(text: str, voice: str = "en-us", speed: int = 160, amplitude: int = 100) -> Audio:
    """Speak ``text`` with espeak-ng (22.05 kHz mono), or flite for a ``flite:NAME`` voice.

    Args:
        text: what to say.
        voice: an espeak-ng voice, optionally with a variant (``en-gb+m7``), or ``flite:slt``.
        speed: words per minute.
        amplitude: espeak-ng amplitude, 0..200 (100 is ordinary, 200 shouting-loud).

    Raises:
        UserError: the synthesizer is missing or fails (the message says which voice).
    """
    if voice.startswith("flite:"):
        return _flite(text, voice.removeprefix("flite:"), speed, amplitude)
    if not espeak_available():
        raise UserError("espeak-ng is not installed: apt-get install espeak-ng")
    cmd = ["espeak-ng", "-v", voice, "-s", str(speed), "-a", str(amplitude), "--stdout", text]
    proc = subprocess.run(cmd, capture_output=True, check=False)
    if proc.returncode != 0 or len(proc.stdout) < 44:
        raise UserError(f"espeak-ng failed for voice {voice!r}: {proc.stderr.decode().strip()}")
    # espeak-ng streams a WAV whose size fields are not filled in; read the chunks by hand.
    rate, pcm = _parse_stream_wav(proc.stdout)
    samples = np.frombuffer(pcm, dtype="<i2").astype(np.float32) / 32768.0
    return Audio(samples, rate)


@functools.cache
def _flite_voices() -> tuple[str, ...]:
    """The voices the installed flite has (asked once: a corpus synthesizes hundreds of clips)."""
    if shutil.which("flite") is None:
        raise UserError("flite is not installed: apt-get install flite")
    listed = subprocess.run(["flite", "-lv"], capture_output=True, text=True, check=False)
    return tuple(listed.stdout.split(":", 1)[-1].split())


def _flite(text: str, voice: str, speed: int, amplitude: int) -> Audio:
    """``text`` in flite's ``voice`` (8 or 16 kHz mono), stretched to ``speed`` words per minute."""
    known = _flite_voices()
    if voice not in known:  # flite would speak in its default voice instead, silently
        raise UserError(f"flite has no voice {voice!r}; it has {', '.join(known)}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "flite.wav"
        stretch = f"duration_stretch={FLITE_RATE / speed:.3f}"
        cmd = ["flite", "-voice", voice, "--setf", stretch, "-t", text, "-o", str(out)]
        proc = subprocess.run(cmd, capture_output=True, check=False)
        if proc.returncode != 0 or not out.exists() or out.stat().st_size <= 44:
            error = proc.stderr.decode().strip() or "no audio"
            raise UserError(f"flite failed for voice {voice!r}: {error}")
        audio = read_wav(out)
    return Audio(audio.samples * (amplitude / 100.0), audio.rate)


def _parse_stream_wav(data: bytes) -> tuple[int, bytes]:
    """The rate and PCM of a 16-bit mono WAV byte string whose size fields may be bogus."""
    if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise UserError("espeak-ng did not produce WAV audio")
    pos, rate, pcm = 12, 22050, b""
    while pos + 8 <= len(data):
        cid, size = data[pos : pos + 4], int.from_bytes(data[pos + 4 : pos + 8], "little")
        body = pos + 8
        if cid == b"fmt ":
            rate = int.from_bytes(data[body + 4 : body + 8], "little")
        if cid == b"data":
            pcm = data[body:]
            break
        pos = body + size + size % 2
    return rate, pcm[: len(pcm) - len(pcm) % 2]


def add_noise(samples: np.ndarray, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """White noise at ``snr_db`` below the speech level (loudest half of the signal)."""
    level = loudness_dbfs(samples, 16000)
    sigma = 10 ** ((level - snr_db) / 20)
    return (samples + rng.normal(0.0, sigma, len(samples))).astype(np.float32)


def speech_stream(
    clips: Sequence[np.ndarray],
    rate: int,
    rng: np.random.Generator,
    gap: float = 1.0,
    floor_dbfs: float = -60.0,
    snr_db: float | None = None,
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Clips joined into one stream, as a microphone would deliver them.

    The clips are separated (and framed) by ``gap`` seconds, over a continuous noise floor at
    ``floor_dbfs``: a room and a microphone never give digital silence, and the Endpointer
    takes noise that follows digital silence for speech. With ``snr_db``, white noise that much
    below the speech level is added to the whole stream as well.

    Returns:
        The stream (float samples) and each clip's (first, end) sample indices in it.
    """
    pause = np.zeros(round(gap * rate), np.float32)
    parts, spans, at = [pause], [], len(pause)
    for clip in clips:
        parts += [clip.astype(np.float32), pause]
        spans.append((at, at + len(clip)))
        at += len(clip) + len(pause)
    x = np.concatenate(parts)
    x = x + rng.normal(0.0, 10 ** (floor_dbfs / 20), len(x)).astype(np.float32)
    if snr_db is not None:
        level = loudness_dbfs(np.concatenate(clips), rate)  # the speech's level, not the pauses'
        x = x + rng.normal(0.0, 10 ** ((level - snr_db) / 20), len(x)).astype(np.float32)
    return x, spans


def spoken_stream(
    phrases: Sequence[str], voice: str = "en-us", speed: int = 160, rate: int = MODEL_RATE
) -> bytes:
    """The phrases spoken one after another, as a microphone would deliver them: 16-bit mono
    PCM at ``rate``, a second apart over a -60 dBFS noise floor (:func:`speech_stream`)."""
    spoken = [synthesize(p, voice, speed) for p in phrases]
    clips = [resample(a.samples, a.rate, rate) for a in spoken]
    x, _ = speech_stream(clips, rate, np.random.default_rng(0))
    return float_to_pcm16(x)


@dataclass(frozen=True)
class CorpusItem:
    """One synthesized utterance on disk.

    Attributes:
        path: the WAV file.
        phrase: what was said (the truth).
        voice: espeak-ng voice.
        speed: words per minute.
        snr_db: signal-to-noise ratio of added noise, or None for clean audio.
    """

    path: Path
    phrase: str
    voice: str
    speed: int
    snr_db: float | None


def build_corpus(
    phrases: Iterable[str],
    voices: Sequence[str],
    speeds: Sequence[int],
    out_dir: str | Path,
    snrs: Sequence[float | None] = (None,),
    seed: int = 0,
) -> list[CorpusItem]:
    """Synthesize every (phrase, voice, speed, noise) combination into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    items = []
    for phrase in phrases:
        for voice in voices:
            for speed in speeds:
                audio = synthesize(phrase, voice, speed)
                for snr in snrs:
                    x = audio.samples if snr is None else add_noise(audio.samples, snr, rng)
                    tag = "clean" if snr is None else f"snr{snr:g}"
                    name = f"{voice}_{speed}_{tag}_{phrase.replace(' ', '-')}.wav"
                    write_wav(out / name, x, audio.rate)
                    items.append(CorpusItem(out / name, phrase, voice, speed, snr))
    return items
