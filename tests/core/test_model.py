"""Planning sweeps: the compiled sweep moves every cell exactly as the one-step backup of its
definition says, bit for bit (and ``expected`` is that backup), and sees a change of the model
at once."""

from __future__ import annotations

import random
from collections.abc import Callable

from teachrl.core.model import RelationalModel
from teachrl.core.qtable import QTable
from teachrl.core.relational import Atom, RAction, RState, Transition

STATES = [RState.of([Atom("at", (str(i),))]) for i in range(12)]
ACTIONS = [RAction.parse(a) for a in ("move(up)", "move(down)", "grasp", "release")]


def definition(
    model: RelationalModel, state: RState, action: RAction, table: QTable, gamma: float
) -> float | None:
    """The backup as the module's docstring writes it, from the raw counts: (R(s, a) +
    sum_s' n(s') gamma^steps max_a' Q(s', a')) / visits, the user's rewards in R; the robot's
    own samples once it has any, else the demonstrations'."""
    cell = model._cells.get(state, {}).get(action)
    if cell is None:
        return None
    samples = cell.own if cell.own.visits else cell.shown
    if samples.visits == 0:
        return None
    future = 0.0
    for (nxt, steps, terminal), count in samples.outcomes.items():
        if not terminal:
            future += count * gamma**steps * table.max_q(nxt)
    return (samples.task_reward + cell.user_reward + future) / samples.visits


def reference_sweep(
    model: RelationalModel,
    table: QTable,
    gamma: float,
    sweeps: int,
    beta: float,
    on_backup: Callable[[RState, RAction, float], object] | None = None,
) -> float:
    """A sweep written from the definition: every tried cell towards ``expected``, in order,
    each backup seeing the values the sweep has set so far (Gauss-Seidel)."""
    change = 0.0
    for sweep in range(sweeps):
        change = 0.0
        for state, row in model._cells.items():
            for action in row:
                target = definition(model, state, action, table, gamma)
                if target is None:
                    continue
                if on_backup is not None and sweep == sweeps - 1:
                    on_backup(state, action, target)
                old = table.q(state, action)
                new = old + beta * (target - old)
                if new != old:
                    table.set(state, action, new)
                change = max(change, abs(new - old))
        if change < 1e-6 and on_backup is None:
            break
    return change


def _random_run(rng: random.Random) -> tuple[RelationalModel, QTable, QTable]:
    model, one, two = RelationalModel(), QTable(), QTable()
    for _ in range(rng.randint(5, 80)):
        t = Transition(
            rng.choice(STATES),
            rng.choice(ACTIONS),
            rng.choice([-1.0, -10.0, 100.0, rng.uniform(-5, 5)]),
            rng.choice(STATES),
            rng.random() < 0.15,
            steps=rng.randint(1, 4),
        )
        model.add(t, shown=rng.random() < 0.3)
        if rng.random() < 0.2:
            model.add_user_reward(t.rstate, t.raction, rng.choice([10.0, -10.0, 50.0]))
    suggested = STATES[: rng.randint(0, len(STATES))]
    for table in (one, two):
        for state in suggested:
            table.add_suggested(state, ACTIONS[0], 3.0)  # suggestions: not bootstrapped on
    return model, one, two


def _cells(table: QTable) -> list[tuple[str, str, float, int, bool]]:
    return [
        (str(s), str(a), e.q, e.updates, e.suggested)
        for s in table.states()
        for a, e in table._cells[s].items()
    ]


def test_a_sweep_is_the_backup_of_its_definition_bit_for_bit() -> None:
    rng = random.Random(7)
    for case in range(200):
        model, fast, slow = _random_run(rng)
        gamma, sweeps, beta = rng.choice([0.9, 0.98]), rng.randint(1, 5), rng.choice([1.0, 0.5])
        seen: list[list[tuple[str, str, float]]] = [[], []]
        hooks = [
            lambda s, a, t, out=out: out.append((str(s), str(a), t)) for out in seen
        ] if case % 2 else [None, None]  # fmt: skip
        got = model.sweep(fast, gamma, sweeps, beta, hooks[0])
        want = reference_sweep(model, slow, gamma, sweeps, beta, hooks[1])
        assert got == want
        assert _cells(fast) == _cells(slow)
        assert seen[0] == seen[1]
        for state in STATES:
            for action in ACTIONS:
                assert model.expected(state, action, fast, gamma) == definition(
                    model, state, action, fast, gamma
                )


def test_a_new_sample_or_user_reward_reaches_the_next_sweep() -> None:
    """The compiled backups are made again after the model changes (not stale ones)."""
    a, b = STATES[0], STATES[1]
    go = ACTIONS[0]
    model, table = RelationalModel(), QTable()
    model.add(Transition(a, go, -1.0, b, True))
    model.sweep(table, 0.9, 1)
    assert table.q(a, go) == -1.0
    model.add(Transition(a, go, 9.0, b, True))
    model.sweep(table, 0.9, 1)
    assert table.q(a, go) == 4.0  # (-1 + 9) / 2
    model.add_user_reward(a, go, 10.0)
    model.sweep(table, 0.9, 1)
    assert table.q(a, go) == 9.0  # (-1 + 9 + 10) / 2
    model.sweep(table, 0.5, 1)  # another discount: nothing non-terminal, the same
    assert table.q(a, go) == 9.0
