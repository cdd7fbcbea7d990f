"""rQ-learning: the update against hand-computed numbers, seeding, choice, determinism."""

import numpy as np
import pytest

from teachrl.core.model import RelationalModel
from teachrl.core.qtable import QTable
from teachrl.core.relational import Atom, RAction, RState, Transition
from teachrl.core.rq import RQConfig, RQLearner

A, B, C = (RState.of([Atom(n)]) for n in "abc")
GO, STAY = RAction.parse("go"), RAction.parse("stay")


def test_update_matches_hand_computation() -> None:
    learner = RQLearner(RQConfig(alpha=0.5, gamma=0.9, generalize=False))
    learner.table.set(B, GO, 10.0)
    learner.table.set(B, STAY, 4.0)
    # Q(A,go) = 0 + 0.5 * (-1 + 0.9 * max(10, 4) - 0) = 4.0
    assert learner.update(A, GO, -1.0, B, terminal=False) == pytest.approx(8.0)
    assert learner.table.q(A, GO) == pytest.approx(4.0)
    # a terminal transition does not bootstrap: 4 + 0.5 * (100 - 4) = 52
    learner.update(A, GO, 100.0, B, terminal=True)
    assert learner.table.q(A, GO) == pytest.approx(52.0)
    # an r-step of 3 primitive steps discounts the bootstrap by gamma ** 3
    learner.update(C, GO, -2.71, B, terminal=False, alpha=1.0, steps=3)
    assert learner.table.q(C, GO) == pytest.approx(-2.71 + 0.9**3 * 10.0)


def test_seeding_enters_shown_pairs_and_replays_them_as_tried_episodes() -> None:
    learner = RQLearner(
        RQConfig(
            gamma=0.9,
            demo_replays=1,
            demo_alpha=1.0,
            seed_sweeps=0,
            planning_sweeps=0,
            generalize=False,
        )
    )
    episode = [Transition(A, GO, -1.0, B, False), Transition(B, GO, 100.0, C, True)]
    assert learner.seed_from_demonstrations([episode]) == 2
    # backward replay: Q(B,go) = 100 first, then Q(A,go) = -1 + 0.9 * 100
    assert learner.table.q(B, GO) == pytest.approx(100.0)
    assert learner.table.q(A, GO) == pytest.approx(89.0)
    assert learner.table.entry(A, GO).shown == 1  # type: ignore[union-attr]
    assert learner.table.actions(A) == [GO]  # the search is focused on what was shown


def test_planning_agrees_with_value_iteration_on_the_empirical_model() -> None:
    learner = RQLearner(RQConfig(gamma=0.9, demo_replays=0, seed_sweeps=200, generalize=False))
    # From A, "go" reaches the goal half of the time and stays in A otherwise.
    ep = [Transition(A, GO, -1.0, A, False), Transition(A, GO, 100.0, B, True)]
    learner.seed_from_demonstrations([ep])
    # Q = 0.5 * 100 + 0.5 * (-1 + 0.9 Q)  =>  Q = 49.5 / 0.55
    assert learner.table.q(A, GO) == pytest.approx(49.5 / 0.55, rel=1e-4)


def test_choice_is_epsilon_greedy_and_none_when_unknown() -> None:
    learner = RQLearner(RQConfig(epsilon=0.5, explore_new=0.0))
    rng = np.random.default_rng(0)
    assert learner.choose(A, rng) is None
    learner.table.set(A, GO, 1.0)
    learner.table.set(A, STAY, 0.0)
    picks = [learner.choose(A, rng) for _ in range(2000)]
    share_stay = sum(p == STAY for p in picks) / len(picks)
    assert 0.2 < share_stay < 0.3  # epsilon/2 of the time the random pick is "stay"
    assert all(learner.choose(A, rng, greedy=True) == GO for _ in range(20))


def test_config_is_validated() -> None:
    for bad in ({"alpha": 0}, {"gamma": 1.5}, {"epsilon": -0.1}, {"planning_rate": 0}):
        with pytest.raises(ValueError):
            RQConfig(**bad)  # type: ignore[arg-type]


def test_restricted_choice_never_repeats_a_known_inapplicable_action() -> None:
    learner = RQLearner(RQConfig(epsilon=1.0, explore_new=0.0))
    rng = np.random.default_rng(0)
    learner.table.set(A, GO, 5.0)  # shown once, but the task says it cannot apply here
    learner.table.set(A, STAY, -1.0)
    assert learner.choose(A, rng, greedy=True) == GO
    picks = {learner.choose(A, rng, candidates=[STAY], restrict=True) for _ in range(200)}
    assert picks == {STAY}
    assert learner.choose(A, rng, greedy=True, candidates=[STAY], restrict=True) == STAY
    assert learner.choose(A, rng, greedy=True, candidates=[], restrict=True) is None


def test_greedy_choice_takes_a_tried_action_over_a_higher_suggestion() -> None:
    """A suggestion (generalization's guess) is chosen greedily only where nothing was tried;
    a real update makes the suggested cell a tried one."""
    learner = RQLearner(RQConfig())
    state = RState.of([Atom("holding")])
    tried, guessed = RAction.parse("move(up)"), RAction.parse("move(down)")
    learner.table.set(state, tried, 1.0)
    learner.table.add(state, guessed)
    learner.table.set(state, guessed, 50.0)
    learner.table.entry(state, guessed).suggested = True  # type: ignore[union-attr]
    rng = np.random.default_rng(0)
    assert learner.choose(state, rng, greedy=True) == tried
    learner.update(state, guessed, 0.0, state, terminal=True)
    assert not learner.table.entry(state, guessed).suggested  # type: ignore[union-attr]
    learner.table.set(state, guessed, 50.0)
    assert learner.choose(state, rng, greedy=True) == guessed


def test_the_robots_own_outcomes_replace_what_a_demonstration_showed() -> None:
    """A shown r-action predicts the robot's outcome only until the robot has tried it."""
    model, table = RelationalModel(), QTable()
    table.set(B, GO, 10.0)
    model.add(Transition(A, GO, -1.0, B, False), shown=True)
    assert model.expected(A, GO, table, 0.9) == pytest.approx(-1.0 + 0.9 * 10.0)
    model.add(Transition(A, GO, -1.0, C, False))  # the robot's own try ends elsewhere
    assert model.expected(A, GO, table, 0.9) == pytest.approx(-1.0)
    assert model.expected(B, GO, table, 0.9) is None  # never tried


def test_user_rewards_are_averaged_over_a_cells_visits() -> None:
    """R(s, a) counts the user's rewards with the task's, over the visits; a cell credited but
    never visited has no backup (and a sweep leaves it alone)."""
    model, table = RelationalModel(), QTable()
    model.add(Transition(A, GO, -1.0, A, True))
    model.add(Transition(A, GO, -1.0, A, True))
    model.add_user_reward(A, GO, 10.0)
    assert model.expected(A, GO, table, 0.9) == pytest.approx((-2.0 + 10.0) / 2)
    model.add_user_reward(B, GO, 5.0)
    assert model.expected(B, GO, table, 0.9) is None
    model.sweep(table, gamma=0.9)
    assert B not in table


def test_a_sweep_moves_each_cell_by_its_rate_and_returns_the_largest_change() -> None:
    """``beta`` is the step towards the backup; the change returned is the largest of the
    sweep, not the last cell's; the model's length counts cells, not r-states."""
    model, table = RelationalModel(), QTable()
    model.add(Transition(A, GO, 10.0, A, True))
    model.add(Transition(A, STAY, 2.0, A, True))
    model.add(Transition(B, GO, 1.0, B, True))
    assert len(model) == 3
    change = model.sweep(table, gamma=0.9, sweeps=1, beta=0.5)
    assert (table.q(A, GO), table.q(A, STAY), table.q(B, GO)) == (5.0, 1.0, 0.5)
    assert change == 5.0
