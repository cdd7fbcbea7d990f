"""Live audio: the microphone (sounddevice or sox's ``rec``) and Endpointer segmentation.

Audio sources are plain iterators of 16-bit mono PCM chunks at 16 kHz, so the speech teacher can
be driven by a file or a test generator exactly as by a microphone.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterable, Iterator
from typing import IO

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


def segment_utterances(
    chunks: Iterable[bytes], rate: int = MODEL_RATE, window: float = 0.3, ratio: float = 0.9
) -> Iterator[bytes]:
    """Cut a PCM stream into utterances with pocketsphinx's voice-activity Endpointer.

    Args:
        chunks: 16-bit mono PCM at ``rate``, in chunks of any size.
        rate: the sample rate (8, 16, 32 or 48 kHz work best).
        window: seconds of audio the speech/non-speech decision looks at.
        ratio: fraction of the window that must agree to switch.

    Yields:
        The PCM of each utterance, as soon as it ends.
    """
    ps = require("pocketsphinx", "speech")
    ep = ps.Endpointer(window=window, ratio=ratio, sample_rate=rate)  # type: ignore[attr-defined]
    size = ep.frame_bytes
    buffer = b""
    speech = bytearray()
    for chunk in chunks:
        buffer += chunk
        while len(buffer) >= size:
            frame, buffer = buffer[:size], buffer[size:]
            was_in_speech = ep.in_speech
            out = ep.process(frame)
            if out is not None:
                speech += out
            if was_in_speech and not ep.in_speech and speech:
                yield bytes(speech)
                speech.clear()
    if ep.in_speech:
        out = ep.end_stream(buffer)
        if out is not None:
            speech += out
    if speech:
        yield bytes(speech)
