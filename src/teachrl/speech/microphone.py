"""Live audio: the microphone (sounddevice or sox's ``rec``) and Endpointer segmentation.

Audio sources are plain iterators of 16-bit mono PCM chunks at 16 kHz, so the speech teacher can
be driven by a file or a test generator exactly as by a microphone.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterable, Iterator
from typing import IO

import numpy as np

from teachrl.errors import MissingExtraError, UserError, require
from teachrl.speech.audio import MODEL_RATE

#: Bytes per chunk read from the microphone (0.1 s of 16-bit audio at 16 kHz).
CHUNK_BYTES = 3200


def _sounddevice_chunks(rate: int) -> Iterator[bytes]:
    try:
        sd = require("sounddevice", "speech")
    except OSError as exc:  # the module imports but PortAudio is missing
        raise UserError(f"no audio library: {exc} (apt-get install libportaudio2)") from None
    try:
        stream = sd.RawInputStream(  # type: ignore[attr-defined]
            samplerate=rate, channels=1, dtype="int16", blocksize=CHUNK_BYTES // 2
        )
        stream.start()
    except Exception as exc:  # PortAudioError has no stable import path
        raise UserError(f"cannot open the microphone: {exc}") from None
    try:
        while True:
            data, _overflowed = stream.read(CHUNK_BYTES // 2)
            yield bytes(data)
    finally:
        stream.stop()
        stream.close()


def _sox_chunks(rate: int) -> Iterator[bytes]:
    cmd = ["rec", "-q", "-t", "raw", "-r", str(rate), "-b", "16", "-c", "1", "-e", "signed", "-"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None
    try:
        first = proc.stdout.read(CHUNK_BYTES)
        if not first:
            err = proc.stderr.read().decode().strip() if proc.stderr else ""
            raise UserError(f"cannot open the microphone with sox rec: {err or 'no audio'}")
        yield first
        yield from read_chunks(proc.stdout)
    finally:
        proc.terminate()
        proc.wait(timeout=2)


def read_chunks(stream: IO[bytes]) -> Iterator[bytes]:
    """A byte stream (a pipe, a file, standard input) in ``CHUNK_BYTES`` chunks, to its end."""
    while chunk := stream.read(CHUNK_BYTES):
        yield chunk


def microphone_chunks(rate: int = MODEL_RATE) -> Iterator[bytes]:
    """PCM chunks from the default microphone: sounddevice when it works, else sox's ``rec``.

    Raises:
        UserError: no microphone or no audio library (a one-line message).
    """
    try:
        import sounddevice  # noqa: F401 - probing only
    except (ImportError, OSError):
        if shutil.which("rec") is None:
            raise MissingExtraError("sounddevice", "speech") from None
        return _sox_chunks(rate)
    return _sounddevice_chunks(rate)


#: Seconds of the stream around the Endpointer's bounds in which the speech's own start and end
#: are looked for: the Endpointer decides on 30 ms frames over a 0.3 s window, so its bounds are
#: rough (its end lies about 0.2 s past the speech).
ENDPOINT_CONTEXT = 0.3
#: Seconds kept ahead of the first and past the last loud 10 ms frame of an utterance. The
#: recognizer was tuned on recordings that start right at the speech and end about 0.35 s after
#: it, and it hears other cuts worse. Measured on the tuning voices (1,798 utterances at 130-190
#: wpm in streams over a -60 dBFS noise floor, clean and 20 dB noise; best phrase / accepted and
#: right / accepted but wrong): lead 0.04 s, trail 0.4 s 91.1 / 85.7 / 5.2%; 0.04/0.34 90.9 /
#: 85.0 / 5.5%; 0.02/0.34 90.1 / 84.1 / 4.9%; 0.08/0.34 90.5 / 79.4 / 4.3%; loud = 10 dB over
#: the room noise (14 dB: 89.8 / 84.5 / 5.8%). The Endpointer's own bounds, on all 2,046
#: utterances: 86.2 / 83.6 / 9.4%; the same utterances cut at their true bounds: 94.1 / 88.9 /
#: 2.8% (at 160 wpm).
UTTERANCE_LEAD = 0.04
UTTERANCE_TRAIL = 0.4
#: A frame is loud when it is this many dB over the room noise ahead of the speech (and within
#: 40 dB of the utterance's loudest frame).
LOUD_OVER_NOISE_DB = 10.0
#: The longest utterance kept whole (seconds); longer speech keeps only its last part.
LONGEST_UTTERANCE = 15.0


def segment_utterances(
    chunks: Iterable[bytes], rate: int = MODEL_RATE, window: float = 0.3, ratio: float = 0.9
) -> Iterator[bytes]:
    """Cut a PCM stream into utterances: the PCM of each, as :func:`utterance_spans` cuts it."""
    for _first, pcm in utterance_spans(chunks, rate, window, ratio):
        yield pcm


def utterance_spans(
    chunks: Iterable[bytes],
    rate: int = MODEL_RATE,
    window: float = 0.3,
    ratio: float = 0.9,
    context: float = ENDPOINT_CONTEXT,
    trim: bool = True,
) -> Iterator[tuple[int, bytes]]:
    """The utterances of a PCM stream, each with where it starts (for aligning with a script).

    pocketsphinx's voice-activity Endpointer finds each utterance roughly; the stretch of the
    stream from ``context`` seconds ahead of its start to ``context`` past its end (stopping
    short of the next utterance) is then trimmed to the speech itself, by frame energy, keeping
    :data:`UTTERANCE_LEAD` ahead and :data:`UTTERANCE_TRAIL` after (:func:`trim_to_speech`).

    Args:
        chunks: 16-bit mono PCM at ``rate``, in chunks of any size.
        rate: the sample rate (8, 16, 32 or 48 kHz work best).
        window: seconds of audio the speech/non-speech decision looks at.
        ratio: fraction of the window that must agree to switch.
        context: seconds around the Endpointer's bounds to look in.
        trim: trim to the speech; False yields the stretch as it is (with ``context`` 0: the
            Endpointer's own bounds).

    Yields:
        (the stream's sample index where the utterance starts, its PCM), as soon as it ends.
    """
    ps = require("pocketsphinx", "speech")
    ep = ps.Endpointer(window=window, ratio=ratio, sample_rate=rate)  # type: ignore[attr-defined]
    size = ep.frame_bytes
    buffer = b""
    history = bytearray()  # the latest stretch of the stream, as 16-bit samples
    origin = 0  # the stream's sample index of history[0]
    idle_keep = int((context + window + 1.0) * rate)  # enough to reach back ahead of a start
    pending: tuple[int, int] | None = None  # samples (first, end) of an ended utterance

    def cut(first: int, end: int) -> tuple[int, bytes]:
        first = max(first, origin)
        pcm = bytes(history[2 * (first - origin) : 2 * max(end - origin, 0)])
        if not trim:
            return first, pcm
        a, b = trim_to_speech(pcm, rate)
        return first + a, pcm[2 * a : 2 * b]

    for chunk in chunks:
        buffer += chunk
        while len(buffer) >= size:
            frame, buffer = buffer[:size], buffer[size:]
            was_in_speech = ep.in_speech
            ep.process(frame)
            history += frame
            now = origin + len(history) // 2
            if was_in_speech and not ep.in_speech:
                first = round((ep.speech_start - context) * rate)
                pending = (first, round((ep.speech_end + context) * rate))
            if pending is not None and (ep.in_speech or now >= pending[1]):
                # The stretch ends early when the next utterance has begun within it.
                end = min(pending[1], round(ep.speech_start * rate)) if ep.in_speech else now
                yield cut(pending[0], min(end, pending[1]))
                pending = None
            if pending is None:
                excess = len(history) // 2 - (
                    round(LONGEST_UTTERANCE * rate) if ep.in_speech else idle_keep
                )
                if excess > 0:
                    del history[: 2 * excess]
                    origin += excess
    history += buffer[: len(buffer) - len(buffer) % 2]
    end = origin + len(history) // 2
    if ep.in_speech:
        ep.end_stream(buffer)
        yield cut(round((ep.speech_start - context) * rate), end)
    elif pending is not None:
        yield cut(pending[0], min(end, pending[1]))


def trim_to_speech(
    pcm: bytes,
    rate: int,
    lead: float = UTTERANCE_LEAD,
    trail: float = UTTERANCE_TRAIL,
    noise_frames: int = 20,
) -> tuple[int, int]:
    """Where to cut a stretch of audio around one utterance: (first, end) sample offsets.

    The first ``noise_frames`` 10 ms frames are taken as room noise; the speech runs from the
    first to the last frame :data:`LOUD_OVER_NOISE_DB` over it, and ``lead`` / ``trail``
    seconds are kept around it (as far as the stretch reaches).
    """
    x = np.frombuffer(pcm, dtype="<i2").astype(np.float64) / 32768.0
    n = max(rate // 100, 1)
    frames = len(x) // n
    if frames == 0:
        return 0, len(x)
    energy = 10 * np.log10(np.mean(x[: frames * n].reshape(frames, n) ** 2, axis=1) + 1e-12)
    top = float(energy.max())
    noise = float(np.median(energy[: min(noise_frames, frames)]))
    level = min(max(noise + LOUD_OVER_NOISE_DB, top - 40.0), top - 1.0)
    loud = np.nonzero(energy > level)[0]
    first = max(int(loud[0]) * n - round(lead * rate), 0)
    end = min((int(loud[-1]) + 1) * n + round(trail * rate), len(x))
    return first, end
