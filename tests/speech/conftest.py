"""Shared speech fixtures: a corpus synthesized once per session with espeak-ng and sox."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from teachrl.core.vocabulary import Vocabulary
from teachrl.speech.corpus import CorpusItem, build_corpus, espeak_available
from teachrl.speech.recognizer import Recognizer, RecognizerConfig
from teachrl.storage.vocabulary import load_vocabulary

if not espeak_available():
    pytest.skip("espeak-ng is not installed", allow_module_level=True)
pytest.importorskip("pocketsphinx")

#: Two tuning voices at an ordinary speed: the tests check behaviour, the benchmark accuracy.
TEST_VOICES = ("en-us", "en-us+f2")


@pytest.fixture(scope="session")
def vocabulary() -> Vocabulary:
    """The default (paper) vocabulary."""
    return load_vocabulary()


@pytest.fixture(scope="session")
def recognizer(vocabulary: Vocabulary) -> Recognizer:
    """One recognizer for the session, each utterance heard on its own: the tests mix voices,
    so it does not adapt to a speaker (``test_adaptation`` covers that)."""
    return Recognizer(vocabulary, RecognizerConfig(adaptation=None))


@pytest.fixture(scope="session")
def corpus_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A session temp directory for synthesized audio."""
    return tmp_path_factory.mktemp("speech")


@pytest.fixture(scope="session")
def corpus(vocabulary: Vocabulary, corpus_dir: Path) -> list[CorpusItem]:
    """Every phrase, two voices, 160 wpm, clean."""
    return build_corpus(vocabulary.phrases, TEST_VOICES, (160,), corpus_dir / "clean")


@pytest.fixture(scope="session")
def sox_file(corpus: list[CorpusItem], corpus_dir: Path) -> SoxMaker:
    """A function that converts a corpus file with sox (rate, channels, effects)."""
    if shutil.which("sox") is None:
        pytest.skip("sox is not installed")
    return SoxMaker(corpus_dir / "sox")


class SoxMaker:
    """Converts files with sox into a directory."""

    def __init__(self, out: Path) -> None:
        self.out = out
        out.mkdir(exist_ok=True)

    def __call__(self, src: Path, name: str, *args: str) -> Path:
        """``sox src [args] out/name``; args are output options then effects."""
        dst = self.out / name
        subprocess.run(["sox", str(src), *args[:4], str(dst), *args[4:]], check=True)
        return dst
