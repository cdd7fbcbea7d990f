"""The recognizer on real people: a few clips per word from the *tuning* speakers of
``shared/speech-real`` (the held-out speakers are for the benchmark alone)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from teachrl.core.vocabulary import Vocabulary
from teachrl.speech.real import RealClip, default_root, load_real, select, speaker_split
from teachrl.speech.recognizer import Recognizer

ROOT = default_root()
#: On the 20 clips below: the best phrase right at least this often, at most this many accepted
#: wrong (the tuning speakers as a whole, each clip alone: about 63% best phrase, 11% accepted
#: but wrong with the filler words; ``bench_speech_real.py --split tuning``).
BEST_AT_LEAST = 0.5
WRONG_AT_MOST = 3
#: Out-of-vocabulary clips below that may become a reward, command or control (the tuning
#: speakers: about 10% with the filler words, 43% without).
OOV_TAKEN_AT_MOST = 0.3
pytestmark = pytest.mark.skipif(ROOT is None, reason="shared/speech-real is not beside the repo")


@pytest.fixture(scope="module")
def clips() -> list[RealClip]:
    assert ROOT is not None
    return load_real(ROOT)


def _first(clips: list[RealClip], words: tuple[str, ...], per_word: int) -> list[RealClip]:
    """The first ``per_word`` tuning clips of each word, in index order."""
    picked: dict[str, list[RealClip]] = defaultdict(list)
    for c in clips:
        if c.split == "tuning" and c.text in words and len(picked[c.text]) < per_word:
            picked[c.text].append(c)
    return [c for w in words for c in picked[w]]


def test_the_split_is_by_speaker_and_fixed(clips: list[RealClip], vocabulary: Vocabulary) -> None:
    sides = defaultdict(set)
    for c in clips:
        sides[c.speaker].add(c.split)
    assert all(len(s) == 1 for s in sides.values())  # no speaker on both sides
    counts = [
        len(select(clips, split, vocabulary.phrases, inside=inside))
        for split in ("tuning", "held-out")
        for inside in (True, False)
    ]
    assert counts == [283, 320, 335, 333]  # as speech/real.py documents
    assert speaker_split("george") == "held-out" and speaker_split("5170b77f") == "tuning"


def test_real_command_words_are_heard(clips: list[RealClip], recognizer: Recognizer) -> None:
    words = ("up", "down", "left", "right", "stop")
    picked = _first(clips, words, 4)
    results = [(c.text, recognizer.recognize_file(c.path)) for c in picked]
    best = np.mean([r.best == w for w, r in results])
    wrong = [(w, r.text) for w, r in results if r.text not in (None, w)]
    assert best >= BEST_AT_LEAST, [(w, r.best) for w, r in results]
    assert len(wrong) <= WRONG_AT_MOST, wrong


def test_real_words_outside_the_vocabulary_are_rejected(
    clips: list[RealClip], recognizer: Recognizer
) -> None:
    words = ("yes", "no", "go", "on", "off", "happy", "house", "three", "seven")
    picked = _first(clips, words, 2)
    taken = [(c.text, r.text) for c in picked if (r := recognizer.recognize_file(c.path)).text]
    assert len(taken) <= OOV_TAKEN_AT_MOST * len(picked), taken
