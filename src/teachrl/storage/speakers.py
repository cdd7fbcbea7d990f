"""Speaker profiles: what the recognizer learned of a teacher's voice, kept between sessions.

A profile is a NumPy ``.npz`` file of the adaptation statistics (``speech.adaptation``): per
Gaussian of the acoustic model, its occupancy and the weighted sum of the speaker's observations,
and how many utterances they came from. It is written atomically after every refit, so a
process that dies keeps what was learned up to its last refit.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from teachrl.errors import UserError
from teachrl.storage.files import write_bytes_atomic

#: The arrays a profile holds.
PROFILE_KEYS = ("occupancy", "observed", "utterances", "frames")


def save_speaker(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """Write a speaker profile (the arrays of :data:`PROFILE_KEYS`) atomically."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{k: arrays[k] for k in PROFILE_KEYS})
    return write_bytes_atomic(path, buffer.getvalue())


def load_speaker(path: str | Path) -> dict[str, np.ndarray] | None:
    """A speaker profile's arrays, or None when the file does not exist yet.

    Raises:
        UserError: the file is not a speaker profile.
    """
    path = Path(path)
    if not path.exists():
        return None
    refused = UserError(
        f"{path}: not a teachrl speaker profile (delete it, or give another --speaker file)"
    )
    if not path.is_file():
        raise refused
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):  # a bare .npy array
            raise refused
        with data:
            arrays = {k: data[k] for k in PROFILE_KEYS}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        # An empty file is an EOFError, which the CLI would otherwise turn into "Aborted."
        raise refused from None
    check_profile(arrays, path)
    return arrays


def check_profile(arrays: dict[str, np.ndarray], path: str | Path) -> None:
    """Refuse a profile whose arrays could not come from the adaptation: wrong types or
    ranks, shapes that do not agree, negative or non-finite statistics.

    Raises:
        UserError: naming the file and what is wrong.
    """
    occupancy, observed = arrays["occupancy"], arrays["observed"]
    utterances, frames = arrays["utterances"], arrays["frames"]
    problem = None
    if any(a.dtype.kind not in "fiu" for a in arrays.values()):
        problem = "arrays that are not numbers"
    elif occupancy.ndim != 3 or observed.ndim != 4 or observed.shape[:3] != occupancy.shape:
        problem = "statistics of mismatched shapes"
    elif utterances.shape != () or frames.shape != ():
        problem = "counts that are not single numbers"
    elif not (np.isfinite(occupancy).all() and np.isfinite(observed).all()):
        problem = "statistics that are not finite"
    elif (occupancy < 0).any() or utterances < 0 or frames < 0:
        problem = "negative counts"
    if problem is not None:
        raise UserError(
            f"{path}: a damaged speaker profile ({problem}); delete it, or give another "
            "--speaker file"
        )
