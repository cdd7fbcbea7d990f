"""The teaching vocabulary: words and short phrases and what they mean (Table 1 of the paper).

A phrase is a *qualifier* (a judgement that becomes a reward: "good" +10, "terrible" -50), a
*command* (an r-action to execute now: "move up" -> ``move(up)``) or a *control* word ("stop",
"undo"; the paper's future work). The vocabulary is data, read from TOML text, so users can edit
it or write another language without touching code.

>>> vocab = parse_vocabulary('''
... [[entry]]
... phrase = "good"
... kind = "qualifier"
... reward = 10
... ''')
>>> vocab.lookup("Good!").reward
10.0
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from teachrl.core.relational import Atom, parse_atom


class MeaningKind(StrEnum):
    """What a phrase does."""

    QUALIFIER = "qualifier"
    COMMAND = "command"
    CONTROL = "control"


CONTROLS = ("stop", "undo")
MAX_REWARD = 1e6
"""A qualifier's reward beyond this (or NaN, or infinite) would swamp every Q-value."""


@dataclass(frozen=True)
class Meaning:
    """What one vocabulary phrase means.

    Attributes:
        phrase: the normalized phrase (lower case, single spaces).
        kind: qualifier, command or control.
        reward: the user reward of a qualifier (0 otherwise).
        command: the action atom of a command (None otherwise).
        control: ``stop`` or ``undo`` for a control word (None otherwise).
        key: an optional single key that means the same in the terminal.
    """

    phrase: str
    kind: MeaningKind
    reward: float = 0.0
    command: Atom | None = None
    control: str | None = None
    key: str | None = None

    def describe(self) -> str:
        """A short human description, e.g. ``qualifier +10`` or ``command move(up)``."""
        if self.kind is MeaningKind.QUALIFIER:
            return f"qualifier {self.reward:+g}"
        if self.kind is MeaningKind.COMMAND:
            return f"command {self.command}"
        return f"control {self.control}"


class VocabularyError(ValueError):
    """A vocabulary file is malformed; the message names the bad entry."""


def normalize_phrase(text: str) -> str:
    """Lower-case, strip punctuation and collapse spaces: ``"Move  UP!"`` -> ``"move up"``."""
    return " ".join(re.sub(r"[^\w\s'-]", " ", text.lower()).split())


class Vocabulary:
    """A validated mapping from phrases (and keys) to meanings."""

    def __init__(self, meanings: list[Meaning], language: str = "en") -> None:
        self.language = language
        self._by_phrase: dict[str, Meaning] = {}
        self._by_key: dict[str, Meaning] = {}
        for m in meanings:
            if m.phrase in self._by_phrase:
                raise VocabularyError(f"phrase {m.phrase!r} appears twice")
            self._by_phrase[m.phrase] = m
            if m.key is not None:
                if m.key in self._by_key:
                    raise VocabularyError(f"key {m.key!r} is bound twice")
                self._by_key[m.key] = m

    def __iter__(self) -> Iterator[Meaning]:
        return iter(self._by_phrase.values())

    def __len__(self) -> int:
        return len(self._by_phrase)

    @property
    def phrases(self) -> list[str]:
        """Every phrase, in file order."""
        return list(self._by_phrase)

    @property
    def words(self) -> list[str]:
        """Every distinct word used by some phrase, sorted (what a recognizer must know)."""
        return sorted({w for p in self._by_phrase for w in p.split()})

    def lookup(self, text: str) -> Meaning | None:
        """The meaning of a phrase (normalized first), or None when it is not in the vocabulary."""
        return self._by_phrase.get(normalize_phrase(text))

    def by_key(self, key: str) -> Meaning | None:
        """The meaning bound to a single key, or None."""
        return self._by_key.get(key)

    def of_kind(self, kind: MeaningKind) -> list[Meaning]:
        """Every meaning of one kind."""
        return [m for m in self if m.kind is kind]

    def commands_for(self, atom: Atom) -> list[Meaning]:
        """The phrases that command ``atom`` (e.g. both "up" and "move upwards")."""
        return [m for m in self if m.command == atom]

    def foreign(self, actions: Iterable[Atom]) -> list[int]:
        """The entries (indices in file order) that command an r-action not among ``actions``:
        a command a task cannot carry out would be offered when the robot asks, and obeyed by
        nothing."""
        known = list(actions)
        return [
            i
            for i, m in enumerate(self)
            if m.kind is MeaningKind.COMMAND and m.command not in known
        ]

    def check_commands(self, actions: Iterable[Atom], task: str) -> None:
        """Make sure every command names one of a task's r-actions (:meth:`foreign`).

        Raises:
            VocabularyError: naming the first other entry and the task's r-actions.
        """
        known = list(actions)
        if foreign := self.foreign(known):
            m = list(self)[foreign[0]]
            raise VocabularyError(
                f"entry {foreign[0] + 1} ({m.phrase!r}): {m.command} is not an r-action of task "
                f"{task} (its r-actions: {', '.join(str(a) for a in known)})"
            )

    def commanding_only(self, actions: Iterable[Atom]) -> Vocabulary:
        """This vocabulary without its :meth:`foreign` commands (the shipped vocabulary for a
        task that brings none: its qualifiers and controls apply to any task, its commands only
        to pick-and-place)."""
        dropped = set(self.foreign(actions))
        return Vocabulary([m for i, m in enumerate(self) if i not in dropped], self.language)


def _entry(raw: Mapping[str, Any], where: str) -> Meaning:
    if not isinstance(raw, Mapping):
        raise VocabularyError(f"{where}: must be a table")
    unknown = set(raw) - {"phrase", "kind", "reward", "command", "control", "key"}
    if unknown:
        raise VocabularyError(f"{where}: unknown field(s) {sorted(unknown)}")
    phrase = raw.get("phrase")
    if not isinstance(phrase, str) or not normalize_phrase(phrase):
        raise VocabularyError(f"{where}: 'phrase' must be a non-empty string")
    where = f"{where} ({phrase!r})"
    kind_text = raw.get("kind")
    try:
        kind = MeaningKind(str(kind_text))
    except ValueError:
        raise VocabularyError(
            f"{where}: 'kind' must be qualifier, command or control, not {kind_text!r}"
        ) from None
    key = raw.get("key")
    if key is not None and (not isinstance(key, str) or len(key) != 1):
        raise VocabularyError(f"{where}: 'key' must be a single character")
    if kind is MeaningKind.QUALIFIER:
        reward = raw.get("reward")
        if isinstance(reward, bool) or not isinstance(reward, (int, float)):
            raise VocabularyError(f"{where}: a qualifier needs a numeric 'reward'")
        if not math.isfinite(reward) or abs(reward) > MAX_REWARD:
            raise VocabularyError(
                f"{where}: 'reward' must be a finite number within +-{MAX_REWARD:g}, not {reward}"
            )
        return Meaning(normalize_phrase(phrase), kind, reward=float(reward), key=key)
    if kind is MeaningKind.COMMAND:
        command = raw.get("command")
        if not isinstance(command, str):
            raise VocabularyError(f"{where}: a command needs 'command', e.g. \"move(up)\"")
        try:
            atom = parse_atom(command)
        except ValueError as exc:
            raise VocabularyError(f"{where}: {exc}") from None
        return Meaning(normalize_phrase(phrase), kind, command=atom, key=key)
    control = raw.get("control")
    if control not in CONTROLS:
        raise VocabularyError(f"{where}: 'control' must be one of {CONTROLS}, not {control!r}")
    return Meaning(normalize_phrase(phrase), kind, control=control, key=key)


def parse_vocabulary(text: str) -> Vocabulary:
    """Parse and validate vocabulary TOML text.

    Raises:
        VocabularyError: naming the bad entry (by index and phrase) and what is wrong.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VocabularyError(f"not valid TOML: {exc}") from None
    entries = data.get("entry")
    if not isinstance(entries, list) or not entries:
        raise VocabularyError("no [[entry]] tables found")
    language = data.get("language", "en")
    meanings = [_entry(raw, f"entry {i + 1}") for i, raw in enumerate(entries)]
    return Vocabulary(meanings, language=str(language))
