"""The Q-table over relational states and actions, built incrementally (sections 3.1 and 3.2).

States and actions are not enumerated in advance: an r-state enters the table when first met and
carries only the r-actions that were shown, commanded or tried in it. That is what focuses the
search on what people demonstrated.

>>> from teachrl.core.relational import Atom, RAction, RState
>>> table = QTable()
>>> s = RState.of([Atom("holding")])
>>> up = RAction.parse("move(up)")
>>> table.add(s, up)
True
>>> table.set(s, up, 3.0)
>>> action, q = table.best(s)
>>> str(action), q
('move(up)', 3.0)
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass
from typing import Any

from teachrl.core.generalization import AtomModel
from teachrl.core.relational import Atom, RAction, RState, parse_atom


@dataclass
class Entry:
    """One Q-table cell: the value, how often it was updated, and how often a person showed it."""

    q: float
    updates: int = 0
    shown: int = 0
    suggested: bool = False
    """The value came from a generalized rule and no experience of this cell yet."""

    def assign(self, value: float) -> None:
        """Set Q from experience (or planning on it): counted as an update, no longer a
        suggestion."""
        self.q = value
        self.updates += 1
        self.suggested = False


@dataclass(frozen=True)
class Rule:
    """A readable line of a policy: ``If <r-state> Then <r-action>  (Q=...)``."""

    rstate: RState
    raction: RAction
    q: float
    updates: int
    shown: int

    def __str__(self) -> str:
        return f"If {self.rstate} Then {self.raction}  (Q={self.q:.2f})"


class QTable:
    """Q-values indexed by r-state, then by r-action; new cells start at ``initial_q``."""

    def __init__(self, initial_q: float = 0.0, generalization: AtomModel | None = None) -> None:
        self.initial_q = initial_q
        self._cells: dict[RState, dict[RAction, Entry]] = {}
        self.generalization = generalization
        """Values r-actions never tried in an r-state (see :mod:`teachrl.core.generalization`)."""

    def __contains__(self, state: object) -> bool:
        return state in self._cells

    def __len__(self) -> int:
        return len(self._cells)

    def states(self) -> Iterator[RState]:
        """Every r-state in the table."""
        return iter(self._cells)

    @property
    def size(self) -> int:
        """The number of (r-state, r-action) cells."""
        return sum(len(v) for v in self._cells.values())

    def actions(self, state: RState) -> list[RAction]:
        """The r-actions known in ``state`` (empty for an unseen r-state)."""
        return list(self._cells.get(state, ()))

    def add_state(self, state: RState) -> bool:
        """Enter ``state`` with no actions; True when it was new."""
        if state in self._cells:
            return False
        self._cells[state] = {}
        return True

    def add(self, state: RState, action: RAction, shown: bool = False) -> bool:
        """Make sure the cell exists; count a demonstration when ``shown``. True when new."""
        row = self._cells.setdefault(state, {})
        entry = row.get(action)
        new = entry is None
        if entry is None:
            entry = row[action] = Entry(self.initial_q)
        if shown:
            entry.shown += 1
        return new

    def cell(self, state: RState, action: RAction) -> Entry:
        """The cell of (s, a), created if needed (the learner's hot path: one lookup)."""
        row = self._cells.get(state)
        if row is None:
            row = self._cells[state] = {}
        entry = row.get(action)
        if entry is None:
            entry = row[action] = Entry(self.initial_q)
        return entry

    def entry(self, state: RState, action: RAction) -> Entry | None:
        """The cell, or None."""
        return self._cells.get(state, {}).get(action)

    def q(self, state: RState, action: RAction) -> float:
        """Q(s, a); ``initial_q`` for a cell that does not exist."""
        entry = self.entry(state, action)
        return self.initial_q if entry is None else entry.q

    def set(self, state: RState, action: RAction, value: float) -> None:
        """Set Q(s, a), creating the cell if needed, and count the update."""
        self.cell(state, action).assign(value)

    def add_suggested(self, state: RState, action: RAction, value: float) -> None:
        """Enter a rule's suggestion: a candidate valued by its rule, not yet experienced here.

        Its value ranks it among the state's actions (so it gets tried), but it is not used to
        bootstrap other states' values until experience confirms it: otherwise optimistic rule
        values would prop up loops of states that never reach the goal.
        """
        new = self.add(state, action)
        entry = self._cells[state][action]
        if new or entry.suggested:
            entry.q = value
            entry.suggested = True

    def row(self, state: RState) -> dict[RAction, float]:
        """Q-values of every known action in ``state``."""
        return {a: e.q for a, e in self._cells.get(state, {}).items()}

    def max_q(self, state: RState) -> float:
        """max_a Q(s, a) over experienced cells (suggestions only when there is nothing else);
        ``initial_q`` when the state has no actions. This is the bootstrap value V(s)."""
        row = self._cells.get(state)
        if not row:
            return self.initial_q
        best = None
        for e in row.values():
            if not e.suggested and (best is None or e.q > best):
                best = e.q
        if best is None:
            return max(e.q for e in row.values())
        return best

    def best(
        self, state: RState, allowed: Collection[Atom] | None = None
    ) -> tuple[RAction, float] | None:
        """The greedy action and its value (ties go to the action entered first), or None;
        with ``allowed``, only among the actions whose atom is in it."""
        row = self._cells.get(state)
        if not row:
            return None
        items = (
            row.items() if allowed is None else [kv for kv in row.items() if kv[0].atom in allowed]
        )
        if not items:
            return None
        # max() keeps the first of equal values: ties go to the action entered first.
        action, entry = max(items, key=lambda kv: kv[1].q)
        return action, entry.q

    def experienced(self, state: RState, among: Collection[Atom] | None = None) -> bool:
        """True when some action of ``state`` has real experience (not only suggestions); with
        ``among``, some action whose atom is one of those (the ones that can apply now)."""
        return any(
            not e.suggested and (among is None or a.atom in among)
            for a, e in self._cells.get(state, {}).items()
        )

    def rules(self) -> list[Rule]:
        """The greedy rule of every r-state with experience, best first (what the learned policy
        does there; untried suggestions are not rules yet)."""
        rules = []
        for state, row in self._cells.items():
            tried = [(a, e) for a, e in row.items() if not e.suggested]
            if not tried:
                continue
            action, entry = max(tried, key=lambda kv: kv[1].q)
            rules.append(Rule(state, action, entry.q, entry.updates, entry.shown))
        rules.sort(key=lambda r: (-r.q, str(r.rstate)))
        return rules

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready representation (states and actions in printed form, in the order they
        entered the table, which decides ties)."""
        return {
            "initial_q": self.initial_q,
            "generalization": (
                self.generalization.to_dict() if self.generalization is not None else None
            ),
            "states": [
                {
                    "rstate": [str(a) for a in state],
                    "actions": [
                        {
                            "raction": str(a),
                            "preconditions": [str(p) for p in a.preconditions],
                            "q": e.q,
                            "updates": e.updates,
                            "shown": e.shown,
                            "suggested": e.suggested,
                        }
                        # In the order entered: ties go to the action entered first (best),
                        # so a copy or a saved policy must keep it to act as the table does.
                        for a, e in row.items()
                    ],
                }
                for state, row in self._cells.items()
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> QTable:
        """Inverse of :meth:`to_dict`."""
        gen = data.get("generalization")
        table = cls(
            float(data.get("initial_q", 0.0)),
            AtomModel.from_dict(gen) if gen is not None else None,
        )
        if "states" not in data:
            raise ValueError("no 'states' list")
        for item in data["states"]:
            if not isinstance(item, dict) or not isinstance(item.get("rstate"), list):
                got = item.get("rstate") if isinstance(item, dict) else item
                raise ValueError(f"an r-state is a list of atoms, not {got!r}")
            if not isinstance(item.get("actions"), list):
                raise ValueError(f"an r-state's actions are a list, not {item.get('actions')!r}")
            state = RState.of(parse_atom(t) for t in item["rstate"])
            table.add_state(state)
            for act in item["actions"]:
                pre = act.get("preconditions")
                action = RAction(
                    parse_atom(act["raction"]),
                    state if pre is None else RState.of(parse_atom(t) for t in pre),
                )
                table.add(state, action)
                entry = table._cells[state][action]
                table.set(state, action, float(act["q"]))
                entry.updates = int(act.get("updates", 0))
                entry.shown = int(act.get("shown", 0))
                entry.suggested = bool(act.get("suggested", False))
        return table

    def copy(self) -> QTable:
        """A deep copy that acts as this table does (policy snapshots, undo, comparisons)."""
        return QTable.from_dict(self.to_dict())


__all__ = ["Atom", "Entry", "QTable", "RAction", "RState", "Rule"]
