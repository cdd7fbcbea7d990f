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
#: Arrays a profile may also hold: the keyword classifier's examples of the speaker from
#: enrolment (``speech.keywords.KeywordSpeaker``).
OPTIONAL_KEYS = ("keyword_words", "keyword_sums", "keyword_counts")


def save_speaker(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """Write a speaker profile (the arrays of :data:`PROFILE_KEYS`, and those of
    :data:`OPTIONAL_KEYS` it has) atomically."""
    buffer = io.BytesIO()
    keys = (*PROFILE_KEYS, *(k for k in OPTIONAL_KEYS if k in arrays))
    np.savez_compressed(buffer, **{k: arrays[k] for k in keys})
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
        f"{path}: not a teachrl speaker profile; give another --speaker file (a new name makes one)"
    )
    if not path.is_file():
        raise refused
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):  # a bare .npy array
            raise refused
        with data:
            arrays = {k: data[k] for k in PROFILE_KEYS}
            arrays.update({k: data[k] for k in OPTIONAL_KEYS if k in data.files})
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
    if any(arrays[k].dtype.kind not in "fiu" for k in PROFILE_KEYS):
        problem = "arrays that are not numbers"
    elif occupancy.ndim != 3 or observed.ndim != 4 or observed.shape[:3] != occupancy.shape:
        problem = "statistics of mismatched shapes"
    elif utterances.shape != () or frames.shape != ():
        problem = "counts that are not single numbers"
    elif not (np.isfinite(occupancy).all() and np.isfinite(observed).all()):
        problem = "statistics that are not finite"
    elif (occupancy < 0).any() or utterances < 0 or frames < 0:
        problem = "negative counts"
    elif any(k in arrays for k in OPTIONAL_KEYS) and not _keyword_examples_ok(arrays):
        problem = "keyword examples of mismatched shapes"
    if problem is not None:
        raise UserError(
            f"{path}: a damaged speaker profile ({problem}); delete it, or give another "
            "--speaker file"
        )


def _keyword_examples_ok(arrays: dict[str, np.ndarray]) -> bool:
    """Whether a profile's keyword examples (:data:`OPTIONAL_KEYS`) are whole and consistent."""
    if not all(k in arrays for k in OPTIONAL_KEYS):
        return False
    words, sums, counts = (arrays[k] for k in OPTIONAL_KEYS)
    return (
        words.ndim == 1
        and words.dtype.kind == "U"
        and sums.ndim == 2
        and counts.shape == words.shape
        and (sums.shape[0] == len(words) or sums.size == 0)
        and bool(np.isfinite(sums).all())
        and bool((counts >= 0).all())
    )
