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
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in PROFILE_KEYS}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        raise UserError(
            f"{path}: not a teachrl speaker profile (delete it, or give another --speaker file)"
        ) from None
    return arrays
