"""Relational states and actions: the vocabulary of the paper's section 3.1.

An *atom* is a ground predicate such as ``dist(h, close)``. An *r-state* is the canonical set of
atoms that hold in a frame; it prints as ``place(in-room) ∧ doors_detected(right, close)``. An
*r-action* is an action predicate with its arguments (``move(up)``) plus the state atoms that make
it applicable (its preconditions).

>>> s = RState.of([Atom("dist", ("h", "close")), Atom("holding")])
>>> str(s)
'dist(h, close) ∧ holding'
>>> parse_atom("move(up)")
Atom(name='move', args=('up',))
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import NamedTuple

_ATOM_RE = re.compile(r"^\s*([A-Za-z_][\w-]*)\s*(?:\(\s*(.*?)\s*\))?\s*$")


class Atom(NamedTuple):
    """A ground atom: a predicate name and constant arguments.

    A named tuple, so hashing and comparison run at C speed: atoms are hashed on every
    Q-table lookup.
    """

    name: str
    args: tuple[str, ...] = ()

    def __repr__(self) -> str:
        return f"Atom(name={self.name!r}, args={self.args!r})"

    def __str__(self) -> str:
        if not self.args:
            return self.name
        return f"{self.name}({', '.join(self.args)})"


def parse_atom(text: str) -> Atom:
    """Parse ``name`` or ``name(a, b)`` into an :class:`Atom`.

    Raises:
        ValueError: if ``text`` is not of that form.

    >>> parse_atom("dist(h, over)").args
    ('h', 'over')
    """
    match = _ATOM_RE.match(text)
    if match is None:
        raise ValueError(f"not an atom: {text!r} (expected name or name(arg, ...))")
    name, inner = match.group(1), match.group(2)
    args: tuple[str, ...] = ()
    if inner:
        args = tuple(part.strip() for part in inner.split(","))
        if any(not a or not re.fullmatch(r"[\w.+-]+", a) for a in args):
            raise ValueError(f"not an atom: {text!r} (bad argument)")
    return Atom(name, args)


@dataclass(frozen=True)
class RState:
    """A relational state: a canonical (sorted, duplicate-free) tuple of atoms.

    Two frames with the same atoms map to the same r-state, which is what makes one entry of the
    Q-table stand for a potentially infinite set of concrete states.
    """

    atoms: tuple[Atom, ...]
    _hash: int = field(init=False, repr=False, compare=False, default=0)

    def __post_init__(self) -> None:
        # r-states key every table; caching the hash makes each lookup one dict probe.
        object.__setattr__(self, "_hash", hash(self.atoms))

    def __hash__(self) -> int:
        return self._hash

    @classmethod
    def of(cls, atoms: Iterable[Atom]) -> RState:
        """Build the canonical r-state of ``atoms``."""
        return cls(tuple(sorted(set(atoms))))

    @classmethod
    def parse(cls, text: str) -> RState:
        """Parse the printed form (``a ∧ b(c)``) back into an r-state."""
        text = text.strip()
        if not text or text == "⊤":
            return cls(())
        return cls.of(parse_atom(part) for part in text.split("∧"))

    def __iter__(self) -> Iterator[Atom]:
        return iter(self.atoms)

    def __contains__(self, atom: object) -> bool:
        return atom in self.atoms

    def __len__(self) -> int:
        return len(self.atoms)

    def issubset(self, other: RState) -> bool:
        """True when every atom of this r-state holds in ``other``."""
        return set(self.atoms) <= set(other.atoms)

    def value(self, name: str, *prefix: str) -> str | None:
        """The last argument of the first atom ``name(prefix..., X)``, or None.

        >>> RState.of([Atom("dist", ("h", "far"))]).value("dist", "h")
        'far'
        """
        n = len(prefix)
        for atom in self.atoms:
            if atom.name == name and atom.args[:n] == prefix and len(atom.args) == n + 1:
                return atom.args[-1]
        return None

    def __str__(self) -> str:
        return " ∧ ".join(str(a) for a in self.atoms) if self.atoms else "⊤"


@dataclass(frozen=True, eq=False)
class RAction:
    """A relational action: an action atom and the state atoms that make it applicable.

    Equality and hashing use only the action atom: the Q-table is indexed by r-state, so the same
    action atom in two r-states is two entries anyway, and the preconditions are documentation of
    where the r-action was first built (the rule's "If" part).
    """

    atom: Atom
    preconditions: RState = field(default=RState(()), compare=False, hash=False)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RAction) and self.atom == other.atom

    def __hash__(self) -> int:
        return hash(self.atom)

    @classmethod
    def parse(cls, text: str) -> RAction:
        """Parse an action atom such as ``move(up)``."""
        return cls(parse_atom(text))

    @property
    def name(self) -> str:
        """The action predicate's name, e.g. ``move``."""
        return self.atom.name

    @property
    def args(self) -> tuple[str, ...]:
        """The action predicate's arguments, e.g. ``('up',)``."""
        return self.atom.args

    def applicable(self, state: RState) -> bool:
        """True when the preconditions hold in ``state``."""
        return self.preconditions.issubset(state)

    def __str__(self) -> str:
        return str(self.atom)


@dataclass(frozen=True)
class Transition:
    """One r-step: (s_R, a_R, r, s'_R), whether s' is terminal, and its primitive steps.

    An r-action lasts until the r-state changes (it stands for every movement of its kind under
    its preconditions), so one r-step may span several primitive steps; ``reward`` is then their
    discounted sum and the bootstrap is discounted by ``gamma ** steps`` (SMDP Q-learning).
    """

    rstate: RState
    raction: RAction
    reward: float
    next_rstate: RState
    terminal: bool
    steps: int = 1
