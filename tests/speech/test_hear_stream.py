"""``teachrl hear --raw`` and ``--mic``: a PCM stream cut into utterances, one result each."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.speech.audio import float_to_pcm16, resample
from teachrl.speech.corpus import synthesize


def _raw(phrases: list[str], rate: int = 16000) -> bytes:
    """The phrases separated by a second of faint room noise, as 16-bit mono PCM at ``rate``."""
    rng = np.random.default_rng(0)
    parts = []
    for p in phrases:
        a = synthesize(p, "en-us", 160)
        parts += [np.zeros(rate, np.float32), resample(a.samples, a.rate, rate)]
    parts.append(np.zeros(rate, np.float32))
    x = np.concatenate(parts)
    return float_to_pcm16(x + rng.normal(0, 0.001, len(x)).astype(np.float32))


def test_raw_stdin_gives_one_json_line_per_utterance() -> None:
    result = CliRunner().invoke(
        app, ["hear", "--raw", "-", "--json"], input=_raw(["terrible", "move upwards"])
    )
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.output.splitlines()]
    assert [d["text"] for d in lines] == ["terrible", "move upwards"]
    assert lines[0]["kind"] == "qualifier" and lines[1]["command"] == "move(up)"


@pytest.mark.parametrize(("rate", "phrase"), [(8000, "move forward"), (44100, "stop")])
def test_raw_file_at_another_rate(tmp_path: Path, rate: int, phrase: str) -> None:
    path = tmp_path / "s.raw"
    path.write_bytes(_raw([phrase], rate))
    result = CliRunner().invoke(app, ["hear", "--raw", str(path), "--rate", str(rate)])
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"'{phrase}' ->")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "give a WAV file"),
        (["--raw"], "--raw needs a FILE"),
        (["--raw", "nowhere.raw"], "no such file"),
        (["--raw", "-", "--rate", "12345"], "not a common sample rate"),
        (["x.wav", "--mic"], "give a WAV file"),
    ],
)
def test_bad_stream_arguments_are_one_line(args: list[str], message: str) -> None:
    result = CliRunner().invoke(app, ["hear", *args], input=b"")
    assert result.exit_code == 2
    assert message in result.output and "Traceback" not in result.output


def test_missing_microphone_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    import teachrl.speech.microphone as microphone
    from teachrl.errors import MissingExtraError

    def no_mic(rate: int = 16000) -> None:
        raise MissingExtraError("sounddevice", "speech")

    monkeypatch.setattr(microphone, "microphone_chunks", no_mic)
    result = CliRunner().invoke(app, ["hear", "--mic"])
    assert result.exit_code == 2
    assert "sounddevice" in result.output and "Traceback" not in result.output
