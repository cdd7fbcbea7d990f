"""Recordings of real people (``shared/speech-real``), split by speaker into tuning and held-out.

The set (Speech Commands v0.02 test clips, CMU AN4, the Free Spoken Digit Dataset; its
``README.md`` names sources and licences) lists each file with its word, speaker and source in
``index.tsv``. Every setting fitted on real speech is fitted on the *tuning* speakers alone and
reported on the *held-out* ones, so a figure on held-out speakers is one on voices nothing was
chosen on. The split is by speaker, never by file (a speaker's clips are all on one side), and
deterministic: a speaker is a tuning speaker when the first byte of the SHA-256 of its id is
even (:func:`speaker_split`). Of the 1,271 clips that puts 283 in-vocabulary and 320
out-of-vocabulary clips on the tuning side, 335 and 333 on the held-out side.
"""

from __future__ import annotations

import csv
import hashlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from teachrl.errors import UserError

Split = Literal["tuning", "held-out"]


def speaker_split(speaker: str) -> Split:
    """Which side of the split a speaker is on: tuning when the first byte of the SHA-256 of
    the speaker id is even, else held-out.

    >>> speaker_split("5170b77f"), speaker_split("george")
    ('tuning', 'held-out')
    """
    return "tuning" if hashlib.sha256(speaker.encode()).digest()[0] % 2 == 0 else "held-out"


@dataclass(frozen=True)
class RealClip:
    """One real recording.

    Attributes:
        path: the WAV file.
        word: what was said (for the multi-word AN4 numbers, words joined by ``_``).
        speaker: the speaker id of its source.
        source: ``speech_commands_v0.02_test``, ``an4`` or ``fsdd``.
    """

    path: Path
    word: str
    speaker: str
    source: str

    @property
    def split(self) -> Split:
        """The speaker's side of the split."""
        return speaker_split(self.speaker)

    @property
    def text(self) -> str:
        """What was said, as words."""
        return self.word.replace("_", " ")


def load_real(root: str | Path) -> list[RealClip]:
    """Every clip of a ``speech-real`` directory, in ``index.tsv`` order.

    Raises:
        UserError: there is no ``index.tsv`` under ``root``.
    """
    index = Path(root) / "index.tsv"
    if not index.is_file():
        raise UserError(f"no real recordings at {root} (index.tsv missing)")
    with index.open(newline="") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    return [
        RealClip(Path(root) / r["word"] / r["file"], r["word"], r["speaker"], r["source"])
        for r in rows
    ]


def select(
    clips: Iterable[RealClip], split: Split, phrases: Iterable[str] | None = None, *, inside: bool
) -> list[RealClip]:
    """The clips of one side of the split whose text is (``inside``) or is not a phrase."""
    known = set(phrases or ())
    return [c for c in clips if c.split == split and (c.text in known) == inside]


def stray_sample(speaker: str, half: int, pool: Iterable[RealClip], n: int = 16) -> list[RealClip]:
    """A fixed sample of other speakers' clips for one enrolment of ``speaker`` (``half``: which
    half of its clips it enrolled on): the ``n`` clips of ``pool`` not by ``speaker`` that come
    first in the order of the SHA-256 of ``speaker:half:path`` (what the enrolment benchmarks
    hear as other people's stray words)."""

    def order(clip: RealClip) -> bytes:
        return hashlib.sha256(f"{speaker}:{half}:{clip.path}".encode()).digest()

    return sorted((c for c in pool if c.speaker != speaker), key=order)[:n]


def default_root() -> Path | None:
    """Where the real recordings are: ``$TEACHRL_SPEECH_REAL``, else the first
    ``shared/speech-real`` beside the working directory or one of its parents (a clone has
    ``shared/`` beside it); None when there is none."""
    import os

    if env := os.environ.get("TEACHRL_SPEECH_REAL"):
        return Path(env)
    for parent in (Path.cwd(), *Path.cwd().parents):
        if (parent / "shared" / "speech-real" / "index.tsv").is_file():
            return parent / "shared" / "speech-real"
    return None
