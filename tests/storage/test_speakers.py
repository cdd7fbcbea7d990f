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
