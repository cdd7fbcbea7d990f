"""Speaker profiles: a damaged file is one line, never "Aborted." or a traceback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from teachrl.errors import UserError
from teachrl.storage.speakers import load_speaker, save_speaker


def _arrays(**changes: np.ndarray) -> dict[str, np.ndarray]:
    arrays = {
        "occupancy": np.ones((2, 3, 4)),
        "observed": np.zeros((2, 3, 4, 5)),
        "utterances": np.array(12),
        "frames": np.array(900),
    }
    arrays.update(changes)
    return arrays


def test_a_profile_round_trips(tmp_path: Path) -> None:
    path = save_speaker(tmp_path / "bob.npz", _arrays())
    loaded = load_speaker(path)
    assert loaded is not None and int(loaded["utterances"]) == 12
    assert np.array_equal(loaded["observed"], np.zeros((2, 3, 4, 5)))
    assert load_speaker(tmp_path / "nobody.npz") is None  # a new speaker


@pytest.mark.parametrize(
    ("write", "message"),
    [
        (lambda p: p.write_bytes(b""), "not a teachrl speaker profile"),
        (lambda p: p.write_text("occupancy = 1\n"), "not a teachrl speaker profile"),
        (
            lambda p: (
                np.save(p.with_suffix(".npy"), np.zeros(3)) or p.with_suffix(".npy").rename(p)
            ),
            "not a teachrl speaker profile",
        ),
        (lambda p: p.mkdir(), "not a teachrl speaker profile"),
        (lambda p: save_speaker(p, _arrays(occupancy=np.full((2, 3, 4), np.nan))), "not finite"),
        (lambda p: save_speaker(p, _arrays(observed=np.zeros((2, 3, 5, 5)))), "mismatched"),
        (lambda p: save_speaker(p, _arrays(utterances=np.array(-4))), "negative"),
        (lambda p: save_speaker(p, _arrays(frames=np.array(["x"]))), "not numbers"),
    ],
)
def test_a_damaged_profile_is_refused_on_one_line(tmp_path: Path, write, message) -> None:
    path = tmp_path / "bob.npz"
    write(path)
    with pytest.raises(UserError, match=message) as info:
        load_speaker(path)
    assert "\n" not in str(info.value) and "--speaker" in str(info.value)


def _examples(**changes: np.ndarray) -> dict[str, np.ndarray]:
    examples = {
        "keyword_words": np.array(["up", "down"]),
        "keyword_sums": np.ones((2, 6)),
        "keyword_counts": np.array([2.0, 0.0]),
    }
    examples.update(changes)
    return examples


def test_a_profile_keeps_the_keyword_examples_of_an_enrolment(tmp_path: Path) -> None:
    path = save_speaker(tmp_path / "bob.npz", {**_arrays(), **_examples()})
    loaded = load_speaker(path)
    assert loaded is not None and list(loaded["keyword_words"]) == ["up", "down"]
    assert np.array_equal(loaded["keyword_counts"], [2.0, 0.0])
    plain = load_speaker(save_speaker(tmp_path / "old.npz", _arrays()))
    assert plain is not None and "keyword_sums" not in plain  # a profile from before


@pytest.mark.parametrize(
    "examples",
    [
        _examples(keyword_sums=np.ones((3, 6))),
        _examples(keyword_counts=np.array([1.0])),
        _examples(keyword_sums=np.full((2, 6), np.inf)),
        _examples(keyword_counts=np.array([-1.0, 0.0])),
        {"keyword_words": np.array(["up"])},
    ],
)
def test_damaged_keyword_examples_are_refused(
    tmp_path: Path, examples: dict[str, np.ndarray]
) -> None:
    path = save_speaker(tmp_path / "bob.npz", {**_arrays(), **examples})
    with pytest.raises(UserError, match="keyword examples"):
        load_speaker(path)
