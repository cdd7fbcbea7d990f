"""An empirical model of the relational MDP, and planning sweeps over it (beyond the paper).

Every r-transition the robot has seen, in demonstrations or in its own episodes, is counted:
which r-state followed each (r-state, r-action), with what reward, after how many steps. A
planning sweep then sets each Q(s, a) towards the model's expected backup

    Q(s, a) <- Q(s, a) + beta * (R(s, a)
                                 + sum_s' P(s' | s, a) * gamma^n * max_a' Q(s', a') - Q(s, a)),

where R includes the user's rewards credited to (s, a). This is certainty-equivalence planning
(Dyna-Q without sampling): since relational states are few, a full sweep costs a few
milliseconds, and it makes one demonstration or one episode count as much as it can. With
``planning_sweeps = 0`` the learner is the paper's plain rQ-learning.

>>> from teachrl.core.qtable import QTable
>>> from teachrl.core.relational import Atom, RAction, RState, Transition
>>> a, b = RState.of([Atom("a")]), RState.of([Atom("b")])
>>> go = RAction.parse("go")
>>> model = RelationalModel()
>>> model.add(Transition(a, go, -1.0, b, False))
>>> model.add(Transition(b, go, 100.0, b, True))
>>> table = QTable()
>>> _ = model.sweep(table, gamma=0.9, sweeps=5, beta=1.0)
>>> table.q(b, go), table.q(a, go)
(100.0, 89.0)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from teachrl.core.qtable import QTable
from teachrl.core.relational import RAction, RState, Transition


@dataclass
class _Samples:
    visits: int = 0
    task_reward: float = 0.0
    """Sum of sampled (discounted) task rewards."""
    outcomes: dict[tuple[RState, int, bool], int] = field(default_factory=dict)
    """(next r-state, steps, terminal) -> count."""

    def add(self, t: Transition, after: RState) -> None:
        """Count ``t``, whose next r-state is ``after`` (the model's one object of it)."""
        self.visits += 1
        self.task_reward += t.reward
        key = (after, t.steps, t.terminal)
        self.outcomes[key] = self.outcomes.get(key, 0) + 1


@dataclass
class _Cell:
    shown: _Samples = field(default_factory=_Samples)
    """What followed (s, a) in people's demonstrations."""
    own: _Samples = field(default_factory=_Samples)
    """What followed (s, a) when the robot did it."""
    user_reward: float = 0.0
    """Sum of user rewards credited to this cell (dynamic shaping), averaged over its visits."""
    backup: _Backup | None = None
    """The cell's backup with the counts multiplied out, for ``backup_gamma`` (None: to be
    made again, after a new sample or user reward)."""
    backup_gamma: float = 0.0

    def compiled(self, gamma: float) -> _Backup | None:
        """The cell's samples with the counts multiplied out, ready for a backup
        (:meth:`RelationalModel.expected`): the reward sum (the task's and the user's, which
        are samples of R(s, a) alike), the visits, and each non-terminal next r-state with
        count x gamma^steps; None when the cell was never tried. The robot's own samples,
        once it has any, replace the demonstrations'."""
        if self.backup is None or self.backup_gamma != gamma:
            samples = self.own if self.own.visits else self.shown
            if samples.visits == 0:
                return None
            futures = tuple(
                (nxt, count * gamma**steps)
                for (nxt, steps, terminal), count in samples.outcomes.items()
                if not terminal
            )
            self.backup = (samples.task_reward + self.user_reward, samples.visits, futures)
            self.backup_gamma = gamma
        return self.backup


_Backup = tuple[float, int, tuple[tuple[RState, float], ...]]


class RelationalModel:
    """Counts of r-transitions and the rewards that came with them."""

    def __init__(self) -> None:
        self._cells: dict[RState, dict[RAction, _Cell]] = {}
        self._states: dict[RState, RState] = {}
        """One object per r-state met: a sweep's lookups then hit by identity, where r-states
        equal but made apart (every frame makes its own) are compared atom by atom."""

    def __len__(self) -> int:
        return sum(len(r) for r in self._cells.values())

    def add(self, t: Transition, shown: bool = False) -> None:
        """Count one transition: ``shown`` for a demonstration, else the robot's own."""
        states = self._states
        here = states.setdefault(t.rstate, t.rstate)
        after = states.setdefault(t.next_rstate, t.next_rstate)
        cell = self._cells.setdefault(here, {}).setdefault(t.raction, _Cell())
        (cell.shown if shown else cell.own).add(t, after)
        cell.backup = None

    def add_user_reward(self, state: RState, action: RAction, reward: float) -> None:
        """Credit (or, negative, take back) a user reward to a cell."""
        state = self._states.setdefault(state, state)
        cell = self._cells.setdefault(state, {}).setdefault(action, _Cell())
        cell.user_reward += reward
        cell.backup = None

    def expected(self, state: RState, action: RAction, table: QTable, gamma: float) -> float | None:
        """The model's one-step backup of (s, a), or None when the cell was never tried.

        The robot's own outcomes, once it has any, replace what the demonstrations showed: a
        person's hand does not move as the robot does (the correspondence problem), so a
        demonstrated r-action only predicts the robot's until the robot has tried it.
        """
        cell = self._cells.get(state, {}).get(action)
        backup = None if cell is None else cell.compiled(gamma)
        if backup is None:
            return None
        reward, visits, futures = backup
        future = 0.0
        for nxt, weight in futures:
            future += weight * table.max_q(nxt)
        return (reward + future) / visits

    def sweep(
        self,
        table: QTable,
        gamma: float,
        sweeps: int = 1,
        beta: float = 1.0,
        on_backup: Callable[[RState, RAction, float], object] | None = None,
    ) -> float:
        """Move every tried cell of ``table`` towards its backup; return the last max change.

        ``on_backup(state, action, target)`` sees every backup of the last sweep (the
        generalization model learns from them too).
        """
        # Each backup is expected()'s (a test holds the sweep to the definition bit for bit);
        # only the lookups are hoisted: each cell's backup is compiled once until it changes,
        # its table entry is found once per call, and V(s') = max_a Q(s', a) is kept until this
        # sweep sets a Q of s'.
        cells = [
            (state, action, backup)
            for state, row in self._cells.items()
            for action, cell in row.items()
            if (backup := cell.compiled(gamma)) is not None
        ]
        entries = [table.entry(state, action) for state, action, _ in cells]
        initial = table.initial_q
        change = 0.0
        for sweep in range(sweeps):
            last = sweep == sweeps - 1
            change = 0.0
            values: dict[RState, float] = {}
            for i, (state, action, (reward, visits, futures)) in enumerate(cells):
                future = 0.0
                for nxt, weight in futures:
                    v = values.get(nxt)
                    if v is None:
                        v = values[nxt] = table.max_q(nxt)
                    future += weight * v
                target = (reward + future) / visits
                if on_backup is not None and last:
                    on_backup(state, action, target)
                entry = entries[i]
                old = initial if entry is None else entry.q
                new = old + beta * (target - old)
                if new != old:
                    if entry is None:
                        entry = entries[i] = table.cell(state, action)
                    entry.assign(new)
                    values.pop(state, None)
                change = max(change, abs(new - old))
            if change < 1e-6 and on_backup is None:
                break
        return change
