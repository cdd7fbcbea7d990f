"""Live audio: the microphone (sounddevice or sox's ``rec``) and Endpointer segmentation.

Audio sources are plain iterators of 16-bit mono PCM chunks at 16 kHz, so the speech teacher can
be driven by a file or a test generator exactly as by a microphone.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import shutil
import subprocess
from collections.abc import Iterable, Iterator
from typing import IO

from teachrl.errors import MissingExtraError, UserError, require
from teachrl.speech.audio import MODEL_RATE

#: What works without a microphone (the end of the one-line error when none opens).
WITHOUT_ONE = (
    "recordings work without one: teachrl hear FILE.wav, and hear --enroll-from DIR to enrol"
)


def no_microphone() -> str:
    """What to do when no microphone opens: the device that ``AUDIODEV`` names when it is
    set, which is the one that did not open."""
    device = os.environ.get("AUDIODEV")
    if device:
        return f"AUDIODEV={device} did not open: set it to a device that records, or unset it"
    return "connect a microphone (or set AUDIODEV to one)"


class NoMicrophone(UserError):
    """No microphone opened: ``why``, what to do about the device, and what works without
    one (a command that has another way on, ``teach``'s keys, gives its own ``without``)."""

    def __init__(self, why: str, without: str = WITHOUT_ONE) -> None:
        self.why = why
        super().__init__(f"{why}; {no_microphone()}; {without}")


def microphone_stopped(why: object) -> UserError:
    """A microphone that stopped in the middle of a stream (unplugged, taken by another
    program): said, rather than the stream ending as if the person had gone quiet."""
    return UserError(f"the microphone stopped: {why}; connect it again and start again")


#: Bytes per chunk read from the microphone (0.1 s of 16-bit audio at 16 kHz).
CHUNK_BYTES = 3200


def _sounddevice_chunks(rate: int) -> Iterator[bytes]:
    try:
        with _quiet_stderr():  # importing initializes PortAudio, which probes ALSA
            sd = require("sounddevice", "speech")
    except OSError as exc:  # the module imports but PortAudio is missing
        raise UserError(f"no audio library: {exc} (apt-get install libportaudio2)") from None
    try:
        with _quiet_stderr():
            stream = sd.RawInputStream(  # type: ignore[attr-defined]
                samplerate=rate, channels=1, dtype="int16", blocksize=CHUNK_BYTES // 2
            )
            stream.start()
    except Exception as exc:  # PortAudioError has no stable import path
        raise NoMicrophone(f"cannot open the microphone: {exc}") from None
    try:
        while True:
            try:
                data, _overflowed = stream.read(CHUNK_BYTES // 2)
            except Exception as exc:  # PortAudioError: the device went away
                raise microphone_stopped(exc) from None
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
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            raise NoMicrophone(f"cannot open the microphone with sox rec: {audio_error(err)}")
        yield first
        yield from read_chunks(proc.stdout)
        # rec records until it is stopped: ending with a failure is the device's (one that
        # ends well, a recording's stand-in, has simply said all it had).
        if proc.wait(timeout=5) != 0:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            raise microphone_stopped(f"sox rec ended ({audio_error(err)})")
    finally:
        proc.terminate()
        proc.wait(timeout=2)


def _opened(chunks: Iterator[bytes]) -> Iterator[bytes]:
    """``chunks`` with its first chunk read now (a device that cannot open raises here)."""
    first = next(chunks, b"")
    return itertools.chain([first] if first else [], chunks)


def audio_error(stderr: str) -> str:
    """The one line that says why an audio program failed, without ALSA's own chatter.

    ALSA's library prints a line per configuration step it fails (eight on a machine with no
    sound card) before the program's own message; only the program's message is kept.

    >>> audio_error("ALSA lib pcm.c:2666:(snd_pcm_open_noupdate) Unknown PCM default\\n"
    ...             "rec FAIL sox: Sorry, there is no default audio device configured\\n")
    'rec FAIL sox: Sorry, there is no default audio device configured'
    """
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    own = [line for line in lines if not line.startswith("ALSA lib")]
    return (own or lines or ["no audio"])[-1]


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Standard error (file descriptor 2) sent to /dev/null for a while: PortAudio's ALSA
    back end writes its failed configuration steps there from C, past Python's sys.stderr."""
    try:
        saved = os.dup(2)
    except OSError:  # no file descriptor 2 to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def read_chunks(stream: IO[bytes]) -> Iterator[bytes]:
    """A byte stream (a pipe, a file, standard input) in ``CHUNK_BYTES`` chunks, to its end."""
    while chunk := stream.read(CHUNK_BYTES):
        yield chunk


def microphone_chunks(rate: int = MODEL_RATE) -> Iterator[bytes]:
    """PCM chunks from the default microphone: sounddevice when it works, else sox's ``rec``.
    The device is opened here, so a missing one says so at once, not after a prompt to speak.

    Raises:
        UserError: no microphone or no audio library (a one-line message).
    """
    try:
        with _quiet_stderr():
            import sounddevice  # noqa: F401 - probing only
    except ImportError:
        if shutil.which("rec") is None:
            raise MissingExtraError("sounddevice", "speech") from None
        return _opened(_sox_chunks(rate))
    except OSError as exc:  # sounddevice is there, the PortAudio library it loads is not
        if shutil.which("rec") is None:
            raise UserError(
                f"no audio library for the microphone: {exc}; install PortAudio "
                "(apt-get install libportaudio2) or sox (apt-get install sox), whose rec "
                "records too"
            ) from None
        return _opened(_sox_chunks(rate))
    return _opened(_sounddevice_chunks(rate))


#: Seconds of the stream kept around the Endpointer's bounds, for the recognizer to find the
#: speech's own start and end in (:func:`teachrl.speech.audio.speech_bounds`): the Endpointer
#: decides on 30 ms frames over a 0.3 s window, so its bounds are rough (its end lies about 0.2 s
#: past the speech). It is more than the trimming's lead and slack (0.04 + 0.3 s), so the
#: stretch's start is always trimmed. Tuning voices in streams (2,046 utterances,
#: ``docs/voice.md``; best phrase / accepted and right / accepted but wrong): the Endpointer's
#: own bounds 85.9 / 83.3 / 9.4%, this stretch as the recognizer trims it 91.3 / 86.7 / 5.7%
#: (``bench_speech.py --voices tuning``).
ENDPOINT_CONTEXT = 0.4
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
) -> Iterator[tuple[int, bytes]]:
    """The utterances of a PCM stream, each with where it starts (for aligning with a script).

    pocketsphinx's voice-activity Endpointer finds each utterance roughly; each is the stretch
    of the stream from ``context`` seconds ahead of its start to ``context`` past its end
    (stopping short of the next utterance), which the recognizer trims to the speech itself.

    Args:
        chunks: 16-bit mono PCM at ``rate``, in chunks of any size.
        rate: the sample rate (8, 16, 32 or 48 kHz work best).
        window: seconds of audio the speech/non-speech decision looks at.
        ratio: fraction of the window that must agree to switch.
        context: seconds kept around the Endpointer's bounds (0: its own bounds).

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
        return first, bytes(history[2 * (first - origin) : 2 * max(end - origin, 0)])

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
                end = min(pending[1], round(ep.speech_start * rate)) if ep.in_speech else pending[1]
                yield cut(pending[0], end)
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
        if buffer:  # a stream that ends on a frame boundary leaves nothing to flush (and the
            # Endpointer's end_stream indexes an empty buffer out of bounds)
            ep.end_stream(buffer)
        yield cut(round((ep.speech_start - context) * rate), end)
    elif pending is not None:
        yield cut(pending[0], min(end, pending[1]))
