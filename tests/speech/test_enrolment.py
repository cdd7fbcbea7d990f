"""Enrolment: labelled utterances of each phrase adapt the recognizer and become a profile."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from checks import assert_one_line_error
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.core.vocabulary import Vocabulary
from teachrl.speech.corpus import spoken_stream
from teachrl.speech.real import default_root, load_real
from teachrl.speech.recognizer import Recognizer, RecognizerConfig
from teachrl.storage.speakers import load_speaker

#: A tuning speaker of the real set with several clips of most in-vocabulary words.
SPEAKER = "692a88e6"


@pytest.fixture(scope="module")
def speaker_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tuning speaker's in-vocabulary clips as DIR/<word>/*.wav (links)."""
    root = default_root()
    if root is None:
        pytest.skip("shared/speech-real is not beside the repository")
    out = tmp_path_factory.mktemp("enrol")
    clips = [c for c in load_real(root) if c.speaker == SPEAKER and c.split == "tuning"]
    assert clips, "the test speaker must be a tuning speaker"
    for c in clips:
        if c.word in ("up", "down", "left", "right", "stop"):
            (out / c.word).mkdir(exist_ok=True)
            os.symlink(c.path.resolve(), out / c.word / c.path.name)
    return out


def test_enrol_from_recordings_saves_a_profile_that_is_heard_with(
    speaker_dir: Path, tmp_path: Path, vocabulary: Vocabulary
) -> None:
    profile = tmp_path / "me.npz"
    n = len(list(speaker_dir.glob("*/*.wav")))
    result = CliRunner().invoke(
        app, ["hear", "--enroll", "--speaker", str(profile), "--enroll-from", str(speaker_dir)]
    )
    assert result.exit_code == 0, result.output
    assert f"speaker profile saved to {profile}" in result.output
    arrays = load_speaker(profile)
    assert arrays is not None
    learned = int(arrays["utterances"])
    assert n - 2 <= learned <= n and f"enrolled {learned} utterances of 5 phrases" in result.output
    # The keyword classifier's examples of the speaker are kept too, one per clip.
    assert list(arrays["keyword_words"])[:5] == ["up", "down", "left", "right", "stop"]
    assert int(arrays["keyword_counts"].sum()) == n and arrays["keyword_sums"].shape[0] == 7
    # A recognizer started on the profile is adapted from its first word, though the profile
    # holds fewer utterances than the unsupervised schedule's first refit.
    from teachrl.speech.recognizer import make_recognizer

    resumed = make_recognizer(speaker=profile)
    assert resumed.adapted >= 1
    assert int(resumed._keyword_speaker.counts.sum()) == n
    again = CliRunner().invoke(
        app, ["hear", "--enroll", "--speaker", str(profile), "--enroll-from", str(speaker_dir)]
    )
    assert again.exit_code == 2 and "exists" in again.output


def test_enrolment_moves_the_model_toward_the_speaker(
    speaker_dir: Path, vocabulary: Vocabulary
) -> None:
    # Enrolled on the speaker's clips, the recognizer hears those words right more often than
    # the shipped model does (in-sample: what the fit was told; the benchmark measures it on
    # clips it did not see).
    from teachrl.speech.enrolment import enroll_recordings, phrase_files

    files = [(p, f) for p, fs in phrase_files(speaker_dir, vocabulary.phrases).items() for f in fs]
    # pocketsphinx's model: the keyword classifier off (trained on this tuning speaker's clips,
    # it hears them all right already).
    shipped = Recognizer(vocabulary, RecognizerConfig(adaptation=None, keywords=False))
    before = np.mean([shipped.recognize_file(f).best == p for p, f in files])
    enrolled = Recognizer(vocabulary, RecognizerConfig(keywords=False))
    report = enroll_recordings(enrolled, files)
    assert report.utterances >= len(files) - 2 and enrolled.adapted >= 1
    after = np.mean([enrolled.recognize_file(f).best == p for p, f in files])
    assert after > before


def test_enrol_on_the_microphone_prompts_each_phrase(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, vocabulary: Vocabulary
) -> None:
    # No audio device here: a stand-in rec plays every phrase in turn, as a teacher would say
    # them when prompted.
    speech = tmp_path / "speech.raw"
    speech.write_bytes(spoken_stream(list(vocabulary.phrases), voice="en-us+m3"))
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "rec").write_text(f"#!/bin/sh\ncat {speech}\n")
    (bin_dir / "rec").chmod(0o755)
    monkeypatch.setitem(sys.modules, "sounddevice", None)
    monkeypatch.setenv("PATH", f"{bin_dir}:{os.environ['PATH']}")
    profile = tmp_path / "mic.npz"
    result = CliRunner().invoke(app, ["hear", "--enroll", "--speaker", str(profile)])
    assert result.exit_code == 0, result.output
    prompts = [line for line in result.output.splitlines() if line.strip().startswith("say:")]
    assert [p.split("say: ", 1)[1] for p in prompts] == list(vocabulary.phrases)
    arrays = load_speaker(profile)
    assert arrays is not None and int(arrays["utterances"]) >= len(vocabulary.phrases) - 3


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--enroll"], "--enroll needs --speaker"),
        (["--enroll", "--speaker", "p.npz", "--no-adapt"], "drop --no-adapt"),
        (["--enroll", "--speaker", "p.npz", "--enroll-from", "nowhere"], "not a directory"),
        (["--enroll", "--speaker", "p.npz", "--repeat", "0"], "--repeat must be"),
        (["x.wav", "--repeat", "3"], "--repeat is for --enroll on the microphone"),  # ignored
    ],
)
def test_bad_enrolment_arguments_are_one_line(
    args: list[str], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, ["hear", *args])
    assert_one_line_error(result.exit_code, result.output, message)


def test_enrol_from_a_folder_without_phrases(tmp_path: Path) -> None:
    (tmp_path / "rec" / "banana").mkdir(parents=True)
    result = CliRunner().invoke(
        app,
        [
            "hear",
            "--enroll",
            "--speaker",
            str(tmp_path / "p.npz"),
            "--enroll-from",
            str(tmp_path / "rec"),
        ],
    )
    assert_one_line_error(result.exit_code, result.output, "no folder named after a phrase")


def test_folders_that_name_no_phrase_are_told(tmp_path: Path) -> None:
    """A misspelt phrase's folder would be left out unseen: enrolment names it."""
    from teachrl.speech.enrolment import stray_folders

    for name in ("up", "move_down", "move_foward", "zorbl"):
        (tmp_path / name).mkdir()
    (tmp_path / "notes.txt").write_text("not a folder")
    phrases = ["up", "move down", "move forward"]
    assert stray_folders(tmp_path, phrases) == ["move_foward", "zorbl"]


def test_an_enrolment_stopped_by_ctrl_c_keeps_what_was_said(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, vocabulary: Vocabulary
) -> None:
    from teachrl.speech import microphone
    from teachrl.speech.microphone import segment_utterances

    said = list(vocabulary.phrases)[:3]  # as prompted, then Ctrl-C
    stream = spoken_stream(said, voice="en-us+m3")

    def person(_chunks: object, rate: int) -> object:
        chunks = (stream[i : i + 3200] for i in range(0, len(stream), 3200))
        yield from segment_utterances(chunks, rate)
        raise KeyboardInterrupt  # Ctrl-C while the fourth prompt waits

    monkeypatch.setattr(microphone, "microphone_chunks", lambda rate: iter(()))
    monkeypatch.setattr(microphone, "segment_utterances", person)
    profile = tmp_path / "mic.npz"
    result = CliRunner().invoke(app, ["hear", "--enroll", "--speaker", str(profile)])
    assert result.exit_code == 130, result.output
    last = result.output.strip().splitlines()[-1]
    assert last.startswith("interrupted: enrolled ") and str(profile) in last, last
    assert "not enrolled" in last
    arrays = load_speaker(profile)
    assert arrays is not None
    enrolled = int(arrays["utterances"])
    assert 1 <= enrolled <= len(said)
    assert last.startswith(f"interrupted: enrolled {enrolled} utterances of {enrolled} phrases")
    # Stopped before anything was learned: nothing is saved.
    monkeypatch.setattr(microphone, "segment_utterances", _interrupted)
    empty = tmp_path / "none.npz"
    result = CliRunner().invoke(app, ["hear", "--enroll", "--speaker", str(empty)])
    assert result.exit_code == 130 and "nothing was saved" in result.output
    assert not empty.exists()


def _interrupted(_chunks: object, _rate: int) -> object:
    raise KeyboardInterrupt  # at the first prompt
    yield b""
