"""``teachrl hear --raw`` and ``--mic``: a PCM stream cut into utterances, one result each."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from checks import assert_one_line_error
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.speech.audio import (
    TRIM_SLACK,
    float_to_pcm16,
    pcm16_to_float,
    resample,
    speech_bounds,
)
from teachrl.speech.corpus import speech_stream, spoken_stream, synthesize
from teachrl.speech.microphone import segment_utterances, utterance_spans
from teachrl.speech.recognizer import Recognizer


def test_raw_stdin_gives_one_json_line_per_utterance() -> None:
    result = CliRunner().invoke(
        app, ["hear", "--raw", "-", "--json"], input=spoken_stream(["terrible", "move upwards"])
    )
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.output.splitlines()]
    assert [d["text"] for d in lines] == ["terrible", "move upwards"]
    assert lines[0]["kind"] == "qualifier" and lines[1]["command"] == "move(up)"
    # Each with the second it starts at, as a long recording's (it had none).
    assert 0 <= lines[0]["start"] < lines[1]["start"]


def test_an_empty_or_silent_stream_is_said_so(tmp_path: Path) -> None:
    """It printed nothing and exited 0, where a silent recording says what it found; an empty
    stream or file holds no audio at all, an error as an empty WAV file is (it exited 0)."""
    empty = CliRunner().invoke(app, ["hear", "--raw", "-"], input=b"")
    assert empty.exit_code == 2
    assert empty.output.strip() == (
        "error: standard input holds no audio (0 bytes); give raw 16-bit mono PCM at --rate 16000"
    )
    (tmp_path / "e.raw").write_bytes(b"")
    empty = CliRunner().invoke(app, ["hear", "--raw", str(tmp_path / "e.raw")])
    assert empty.exit_code == 2 and "e.raw holds no audio (0 bytes)" in empty.output
    silent = CliRunner().invoke(app, ["hear", "--raw", "-", "--json"], input=bytes(2 * 16000))
    assert silent.exit_code == 0 and silent.stdout == ""  # stdout stays JSON lines: none
    assert silent.stderr.strip() == "(no speech found in 1.0 s of audio)"


def test_a_wav_file_given_as_raw_is_refused(tmp_path: Path) -> None:
    """Its header was heard as sound and the rest at --rate's rate, without a word."""
    from teachrl.speech.audio import write_wav

    a = synthesize("good")
    wav = tmp_path / "good.wav"
    write_wav(wav, a.samples, a.rate)
    result = CliRunner().invoke(app, ["hear", "--raw", str(wav)])
    assert_one_line_error(result.exit_code, result.output, f"{wav} is a WAV file: give it wi")
    piped = CliRunner().invoke(app, ["hear", "--raw", "-"], input=wav.read_bytes())
    assert_one_line_error(piped.exit_code, piped.output, "standard input is a WAV file")


@pytest.mark.parametrize(("rate", "phrase"), [(8000, "move forward"), (44100, "stop")])
def test_raw_file_at_another_rate(tmp_path: Path, rate: int, phrase: str) -> None:
    path = tmp_path / "s.raw"
    path.write_bytes(spoken_stream([phrase], rate=rate))
    result = CliRunner().invoke(app, ["hear", "--raw", str(path), "--rate", str(rate)])
    assert result.exit_code == 0, result.output
    start, said = result.output.split(" s  ", 1)
    assert float(start) >= 0 and said.startswith(f"'{phrase}' ->")


def test_raw_from_a_named_pipe(tmp_path: Path) -> None:
    """A FIFO (as ``<(...)`` gives) is no regular file, but is read like one."""
    import threading

    fifo = tmp_path / "stream"
    os.mkfifo(fifo)
    stream = spoken_stream(["stop"])
    writer = threading.Thread(target=fifo.write_bytes, args=(stream,), daemon=True)
    writer.start()
    result = CliRunner().invoke(app, ["hear", "--raw", str(fifo)])
    writer.join(timeout=30)
    assert result.exit_code == 0, result.output
    assert result.output.split(" s  ", 1)[1].startswith("'stop' ->")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "give a WAV file"),
        (["--raw"], "--raw needs a FILE"),
        (["--raw", "nowhere.raw"], "no such file"),
        (["--raw", "-", "--rate", "12345"], "not a common sample rate"),
        (["x.wav", "--mic"], "not both"),
        (["-"], "add --raw"),
    ],
)
def test_bad_stream_arguments_are_one_line(args: list[str], message: str) -> None:
    result = CliRunner().invoke(app, ["hear", *args], input=b"")
    assert_one_line_error(result.exit_code, result.output, message)


def test_missing_microphone_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    import teachrl.speech.microphone as microphone
    from teachrl.errors import MissingExtraError

    def no_mic(rate: int = 16000) -> None:
        raise MissingExtraError("sounddevice", "speech")

    monkeypatch.setattr(microphone, "microphone_chunks", no_mic)
    result = CliRunner().invoke(app, ["hear", "--mic"])
    assert_one_line_error(result.exit_code, result.output, "sounddevice")


def _fake_rec(tmp_path: Path, body: str) -> str:
    """A ``rec`` program on PATH (sox's recorder) that runs ``body`` instead of recording."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    rec = bin_dir / "rec"
    rec.write_text(f"#!/bin/sh\n{body}\n")
    rec.chmod(0o755)
    return f"{bin_dir}:{os.environ['PATH']}"


def _without_sounddevice(monkeypatch: pytest.MonkeyPatch) -> None:
    """As on a machine without PortAudio: the microphone is read with sox's ``rec``."""
    monkeypatch.setitem(sys.modules, "sounddevice", None)


def test_microphone_through_sox_rec(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # No audio device here: a stand-in rec streams speech as the real one would (raw s16 mono,
    # at the rate asked for), through the same pipe, segmentation and recognition.
    speech = tmp_path / "speech.raw"
    speech.write_bytes(spoken_stream(["excellent", "go to your right"]))
    _without_sounddevice(monkeypatch)
    monkeypatch.setenv("PATH", _fake_rec(tmp_path, f"cat {speech}"))
    result = CliRunner().invoke(app, ["hear", "--mic", "--json"])
    assert result.exit_code == 0, result.output
    texts = [json.loads(line)["text"] for line in result.output.splitlines()]
    assert texts == ["excellent", "go to your right"]


def test_a_microphone_that_cannot_open_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _without_sounddevice(monkeypatch)
    failing = "echo \"rec FAIL formats: can't open input 'default'\" >&2; exit 1"
    monkeypatch.setenv("PATH", _fake_rec(tmp_path, failing))
    result = CliRunner().invoke(app, ["hear", "--mic"])
    assert result.exit_code == 2
    assert "cannot open the microphone with sox rec" in result.output
    assert "can't open input" in result.output and "Traceback" not in result.output


def test_stream_utterances_trim_to_the_shape_of_a_recording() -> None:
    spoken = [synthesize(p, "en-us", 160) for p in ("bad", "move down")]
    clips = [resample(a.samples, a.rate) for a in spoken]
    x, spans = speech_stream(clips, 16000, np.random.default_rng(0))
    pcm = float_to_pcm16(x)
    chunks = [pcm[i : i + 3200] for i in range(0, len(pcm), 3200)]
    cuts = list(utterance_spans(chunks))
    assert len(cuts) == 2
    for (first, audio), (start, end) in zip(cuts, spans, strict=True):
        # The stretch holds the whole clip with room to spare, and trimmed it has about the
        # clip's shape (espeak-ng's clips start at the speech and end with ~0.35 s of silence),
        # the shape the recognizer was tuned on: its end is cut only where more than the slack
        # would go.
        a, b = speech_bounds(pcm16_to_float(audio), 16000)
        assert first < start and abs(first + a - start) < 0.06 * 16000
        assert end - 0.15 * 16000 < first + b < end + (TRIM_SLACK + 0.1) * 16000
    assert [p for _, p in cuts] == list(segment_utterances(chunks))


def test_a_recording_with_long_silences_is_heard_like_a_tight_one(recognizer: Recognizer) -> None:
    a = synthesize("move down", "en-gb-x-rp", 160)
    x = resample(a.samples, a.rate)
    rng = np.random.default_rng(0)
    padded = np.r_[np.zeros(8000), x, np.zeros(16000)] + rng.normal(0, 1e-3, len(x) + 24000)
    first, end = speech_bounds(padded, 16000)
    assert abs(first - 8000) < 0.06 * 16000 and abs(end - (8000 + len(x))) < 0.15 * 16000
    assert recognizer.recognize(padded.astype(np.float32)).text == "move down"
