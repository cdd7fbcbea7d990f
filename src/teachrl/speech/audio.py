"""Audio in: WAV files and raw PCM turned into the 16 kHz mono float signal the recognizer wants.

Everything here is plain numpy and the standard library (``wave``), so reading and resampling
work without sox or any audio library. Signals are float32 arrays in [-1, 1].
"""

from __future__ import annotations

import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teachrl.errors import UserError

#: The rate the acoustic model was trained at.
MODEL_RATE = 16000
#: The lowest rate a recording may have: telephone speech (8 kHz) keeps the band up to 4 kHz
#: that tells words apart; at 4 kHz "good" was heard, confidently, as "goal".
MIN_RATE = 8000


@dataclass(frozen=True)
class Audio:
    """A mono signal and its sample rate.

    Attributes:
        samples: float32 samples in [-1, 1].
        rate: samples per second.
    """

    samples: np.ndarray
    rate: int

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return len(self.samples) / self.rate if self.rate else 0.0


def _decode_frames(raw: bytes, width: int, channels: int) -> np.ndarray:
    """PCM bytes of ``width`` bytes per sample -> float32 array of shape (frames, channels)."""
    if width == 1:  # 8-bit WAV is unsigned
        data = (np.frombuffer(raw, dtype=np.uint8).astype(np.float32) - 128.0) / 128.0
    elif width == 2:
        data = np.frombuffer(raw, dtype="<i2").astype(np.float32) / 32768.0
    elif width == 3:
        b = np.frombuffer(raw, dtype=np.uint8).reshape(-1, 3).astype(np.int32)
        v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        v = np.where(v >= 1 << 23, v - (1 << 24), v)
        data = v.astype(np.float32) / float(1 << 23)
    elif width == 4:
        data = np.frombuffer(raw, dtype="<i4").astype(np.float32) / float(1 << 31)
    else:
        raise UserError(f"unsupported WAV sample width: {width} bytes")
    return data.reshape(-1, channels)


def read_wav(path: str | Path) -> Audio:
    """Read a PCM WAV file at any rate from 8 kHz up and any channel count, mixed down to mono.

    Raises:
        UserError: the file is missing, is not a WAV file, or uses an encoding we cannot read
            (the message names the file).
    """
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{p} is a directory; give a WAV file")
    if not p.is_file():
        raise UserError(f"audio file not found: {p}")
    if p.stat().st_size == 0:
        raise UserError(f"{p} is empty (0 bytes); record it again, or give another WAV file")
    try:
        with wave.open(str(p), "rb") as w:
            channels, width, rate = w.getnchannels(), w.getsampwidth(), w.getframerate()
            claimed = w.getnframes()
            raw = w.readframes(claimed)
        _check_length(p, claimed, len(raw) // max(width * channels, 1))
    except wave.Error as exc:
        # The wave module refuses WAVE_FORMAT_EXTENSIBLE, which sox writes for > 16 bits.
        parsed = _read_extensible(p, p.read_bytes()) if "65534" in str(exc) else None
        if parsed is None:
            raise UserError(
                f"{p} is not a readable PCM WAV file ({exc}); convert it to 16-bit PCM WAV, "
                f"e.g. ffmpeg -i '{p}' -acodec pcm_s16le out.wav (sox reads no mp3 without "
                "its mp3 handler)"
            ) from None
        channels, width, rate, raw = parsed
    except EOFError:  # the wave module's EOFError has no message
        raise UserError(
            f"{p} is not a readable PCM WAV file (it ends inside its header); convert it, e.g. "
            f"sox '{p}' -b 16 out.wav"
        ) from None
    if rate <= 0 or channels <= 0:
        raise UserError(f"{p}: WAV header has rate {rate} and {channels} channels")
    if rate < MIN_RATE:
        raise UserError(
            f"{p} is sampled at {rate} Hz, too low to tell words apart (at least {MIN_RATE} Hz; "
            "resampling cannot restore what was lost): record it again at 16000 Hz"
        )
    frames = _decode_frames(raw[: len(raw) - len(raw) % (width * channels)], width, channels)
    if len(frames) == 0:
        raise UserError(f"{p} holds no audio (0 samples); record it again, or give another file")
    return Audio(frames.mean(axis=1).astype(np.float32), rate)


def _check_length(path: Path, claimed: int, held: int) -> None:
    """Refuse a WAV whose header promises more frames than the file holds.

    Such a file was cut short (a recorder killed mid-write, a partial copy): what is there may
    be half a word, which the recognizer would hear, confidently, as another phrase.

    Raises:
        UserError: ``held`` < ``claimed``, naming both and how to repair the header.
    """
    if held < claimed:
        raise UserError(
            f"{path}: the WAV header promises {claimed} frames but the file holds {held} (it was "
            f"cut short): record it again, or rewrite the header over what is there, e.g. "
            f"sox --ignore-length '{path}' fixed.wav"
        )


def _read_extensible(path: Path, data: bytes) -> tuple[int, int, int, bytes] | None:
    """(channels, bytes per sample, rate, PCM) of an extensible-format integer PCM WAV, or None.

    Raises:
        UserError: the data chunk is shorter than its header says (:func:`_check_length`).
    """
    if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        return None
    pos, fmt, pcm, claimed = 12, None, None, 0
    while pos + 8 <= len(data):
        cid, size = data[pos : pos + 4], int.from_bytes(data[pos + 4 : pos + 8], "little")
        body = data[pos + 8 : pos + 8 + size]
        if cid == b"fmt ":
            fmt = body
        elif cid == b"data":
            pcm, claimed = body, size
        pos += 8 + size + size % 2
    if fmt is None or pcm is None or len(fmt) < 40:
        return None
    channels = int.from_bytes(fmt[2:4], "little")
    rate = int.from_bytes(fmt[4:8], "little")
    bits = int.from_bytes(fmt[14:16], "little")
    subformat = int.from_bytes(fmt[24:26], "little")
    if subformat != 1:  # only integer PCM (not float, not compressed)
        return None
    frame = max(channels * (bits // 8), 1)
    _check_length(path, claimed // frame, len(pcm) // frame)
    return channels, bits // 8, rate, pcm


def pcm16_to_float(data: bytes) -> np.ndarray:
    """Little-endian signed 16-bit mono PCM bytes -> float32 samples (odd last byte dropped)."""
    return (
        np.frombuffer(data[: len(data) - len(data) % 2], dtype="<i2").astype(np.float32) / 32768.0
    )


def float_to_pcm16(samples: np.ndarray) -> bytes:
    """Float samples -> little-endian signed 16-bit PCM bytes, clipping at full scale."""
    return (np.clip(samples, -1.0, 32767 / 32768) * 32768.0).astype("<i2").tobytes()


def resample(samples: np.ndarray, rate: int, target: int = MODEL_RATE) -> np.ndarray:
    """Band-limited resampling of a whole utterance by FFT (exact for the short clips we decode).

    The spectrum is truncated (down-sampling, which removes everything above the new Nyquist
    frequency, so nothing aliases) or zero-padded (up-sampling).
    """
    if rate == target or len(samples) == 0:
        return samples.astype(np.float32)
    n_out = round(len(samples) * target / rate)
    # Pad to an even length so the Nyquist bin is well defined, and a little past the end so the
    # circular FFT does not wrap the last samples onto the first.
    pad = len(samples) // 16 + 64
    x = np.concatenate([samples.astype(np.float64), np.zeros(pad)])
    spec = np.fft.rfft(x)
    n_pad_out = round(len(x) * target / rate)
    k = n_pad_out // 2 + 1
    out_spec = np.zeros(k, dtype=complex)
    m = min(k, len(spec))
    out_spec[:m] = spec[:m]
    y = np.fft.irfft(out_spec, n_pad_out) * (n_pad_out / len(x))
    return y[:n_out].astype(np.float32)


def write_wav(path: str | Path, samples: np.ndarray, rate: int, channels: int = 1) -> None:
    """Write 16-bit PCM WAV (mono samples are duplicated when ``channels`` > 1); for corpora."""
    data = np.repeat(samples[:, None], channels, axis=1).reshape(-1)
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(float_to_pcm16(data))


#: Seconds kept ahead of the first and past the last loud 10 ms frame when input is trimmed to
#: its speech (:func:`speech_bounds`). The recognizer was tuned on recordings that start at the
#: speech and end about 0.35 s after it (espeak-ng's files) and hears other cuts worse: the
#: tuning voices' 2,046 utterances with 0.5 s of room noise ahead and 1 s after, as a person's
#: recording has (best phrase / accepted and right / accepted but wrong; ``bench_speech.py
#: --voices tuning --padded``): untrimmed 88.8 / 84.7 / 8.6%, trimmed 92.1 / 86.4 / 4.5%. Lead
#: and trail were chosen on streams (``docs/voice.md``): 0.04/0.4 s against 0.02/0.34,
#: 0.04/0.34 and 0.08/0.34.
SPEECH_LEAD = 0.04
SPEECH_TRAIL = 0.4
#: Seconds an end of the input must lose, at least, to be trimmed: the weak first and last
#: sounds of a word ("up", "stop" in noise) can lie under the loudness threshold, so trimming
#: audio that is already about the tuned shape would clip them. Trimmed always, the held-out
#: voices' tight files went from 89.2% to 88.5%; with 0.2 s, 47 of the 2,046 tuning files were
#: still cut (all ends of noisy words ending in a stop or an s); with 0.3 s none is.
TRIM_SLACK = 0.3
#: A frame is loud when it is this many dB over the room noise (and within 40 dB of the loudest).
LOUD_OVER_NOISE_DB = 10.0


def speech_bounds(
    samples: np.ndarray,
    rate: int,
    lead: float = SPEECH_LEAD,
    trail: float = SPEECH_TRAIL,
    noise_percentile: float = 10.0,
    slack: float = TRIM_SLACK,
) -> tuple[int, int]:
    """Where the speech in a stretch of audio is: (first, end) sample indices to cut at.

    The room noise is the ``noise_percentile`` of the 10 ms frame energies; the speech runs from
    the first to the last frame :data:`LOUD_OVER_NOISE_DB` over it, and ``lead`` / ``trail``
    seconds are kept around that. An end is cut only where it would lose more than ``slack``
    seconds: audio already about that shape is left whole.

    >>> x = np.r_[np.zeros(8000), 0.3 * np.sin(np.arange(8000) * 0.2), np.zeros(16000)]
    >>> speech_bounds(x, 16000)
    (7360, 22400)
    >>> speech_bounds(x[6000:20000], 16000)  # little silence either side: left whole
    (0, 14000)
    """
    n = max(rate // 100, 1)
    frames = len(samples) // n
    if frames == 0:
        return 0, len(samples)
    x = np.asarray(samples[: frames * n], dtype=np.float64).reshape(frames, n)
    energy = 10 * np.log10(np.mean(x**2, axis=1) + 1e-12)
    top = float(energy.max())
    noise = float(np.percentile(energy, noise_percentile))
    level = min(max(noise + LOUD_OVER_NOISE_DB, top - 40.0), top - 1.0)
    loud = np.nonzero(energy > level)[0]
    first = int(loud[0]) * n - round(lead * rate)
    end = (int(loud[-1]) + 1) * n + round(trail * rate)
    keep = round(slack * rate)
    return (first if first > keep else 0), (end if len(samples) - end > keep else len(samples))
