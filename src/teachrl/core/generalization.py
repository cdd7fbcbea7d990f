"""Relational generalization: Q estimates for r-state/r-action pairs never tried (beyond the
paper).

The tabular Q of rQ-learning knows only the cells that were shown or tried. To act well in new
instances of the task, the learner also fits a linear model over the atoms of the r-state, one
weight per (action atom, state atom) pair plus one per action:

    Q_hat(s, a) = w[a] + sum over atoms p of s of w[a, p]

so that what was learned about ``move(left)`` under ``side(w, right)`` in one r-state carries to
every r-state with that atom. The values of pick-and-place are close to additive over axes
(moving along one axis changes one ``dist`` atom), which is why so few weights go so far. It is
fitted with normalized least-mean-squares on the same targets as the table, and used only to
rank and initialize r-actions the table does not have yet.

>>> from teachrl.core.relational import Atom, RAction, RState
>>> model = AtomModel(rate=0.5)
>>> s = RState.of([Atom("side", ("w", "right")), Atom("holding")])
>>> left = RAction.parse("move(left)")
>>> for _ in range(20):
...     _ = model.fit(s, left, 10.0)
>>> round(model.predict(s, left), 3)
10.0
>>> t = RState.of([Atom("side", ("w", "right"))])
>>> model.predict(t, left) > 5
True
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from teachrl.core.relational import Atom, RAction, RState, parse_atom


class AtomModel:
    """A linear Q estimate over (action atom, state atom) indicator features."""

    def __init__(self, rate: float = 0.3) -> None:
        if not 0 < rate <= 1:
            raise ValueError(f"rate must be in (0, 1], got {rate}")
        self.rate = rate
        # action atom -> state atom (None: the action's bias) -> weight
        self._w: dict[Atom, dict[Atom | None, float]] = {}
        self._n: dict[Atom, int] = {}

    def __len__(self) -> int:
        return sum(len(w) for w in self._w.values())

    def known(self, action: RAction) -> bool:
        """True once the model has been fitted on at least one cell of ``action``."""
        return self._n.get(action.atom, 0) > 0

    def predict(self, state: RState, action: RAction) -> float:
        """Q_hat(s, a)."""
        w = self._w.get(action.atom)
        if w is None:
            return 0.0
        get = w.get
        return get(None, 0.0) + sum(get(p, 0.0) for p in state.atoms)

    def fit(self, state: RState, action: RAction, target: float, weight: float = 1.0) -> float:
        """One normalized LMS step of Q_hat(s, a) towards ``target``; returns the error before."""
        error = target - self.predict(state, action)
        self.nudge(state, action, self.rate * weight * error)
        return error

    def nudge(self, state: RState, action: RAction, delta: float) -> None:
        """Move Q_hat(s, a) by ``delta``, spread evenly over its features: a gradient step on a
        linear policy's preferences (COACH's actor), where :meth:`fit` steps towards a target."""
        w = self._w.setdefault(action.atom, {})
        step = delta / (len(state.atoms) + 1)
        get = w.get
        w[None] = get(None, 0.0) + step
        for p in state.atoms:
            w[p] = get(p, 0.0) + step
        self._n[action.atom] = self._n.get(action.atom, 0) + 1

    def supported(self, action: RAction) -> bool:
        """True when every precondition atom of ``action`` was seen with it in training.

        The weight of an (action, atom) pair never fitted is zero, so the estimate of, say,
        ``move(back)`` under ``side(d, back)`` would come from the other atoms alone, as if the
        direction did not matter. A rule is only trusted where its preconditions were seen.
        """
        w = self._w.get(action.atom)
        return w is not None and all(p in w for p in action.preconditions.atoms)

    def rank(self, state: RState, actions: Iterable[RAction]) -> list[tuple[RAction, float]]:
        """``actions`` the model knows, with their estimates, best first; those whose
        preconditions are supported by training come first, the others only when none is."""
        known = [a for a in actions if self.known(a)]
        trusted = [a for a in known if self.supported(a)] or known
        scored = [(a, self.predict(state, a)) for a in trusted]
        scored.sort(key=lambda item: -item[1])
        return scored

    def actions(self) -> list[Atom]:
        """The action atoms the model values (those it was fitted on)."""
        return list(self._w)

    def finite(self) -> bool:
        """Whether every weight is a finite number (a loaded model's check)."""
        return all(math.isfinite(w) for row in self._w.values() for w in row.values())

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready representation (atoms in printed form; ``null`` for the action's bias)."""
        return {
            "rate": self.rate,
            "weights": [
                [str(a), None if p is None else str(p), w]
                for a, row in self._w.items()
                for p, w in row.items()
            ],
            "fitted": {str(a): n for a, n in self._n.items()},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AtomModel:
        """Inverse of :meth:`to_dict`."""
        model = cls(float(data.get("rate", 0.3)))
        for a, p, w in data.get("weights", []):
            row = model._w.setdefault(parse_atom(a), {})
            row[None if p is None else parse_atom(p)] = float(w)
        model._n = {parse_atom(a): int(n) for a, n in data.get("fitted", {}).items()}
        return model
