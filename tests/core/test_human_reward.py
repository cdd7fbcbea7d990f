"""TAMER's and COACH's updates, and what their learners leave alone."""

from __future__ import annotations

import numpy as np
import pytest

from teachrl.core import Atom, QTable, RAction, RState, Transition
from teachrl.core.generalization import AtomModel
from teachrl.core.human_reward import (
    CoachLearner,
    TamerLearner,
    coach_rule,
    softmax,
    tamer_rule,
)
from teachrl.core.shaping import Shaper, additive_rule

S = RState.of([Atom("far")])
UP, DOWN, LEFT = (RAction.parse(f"move({d})") for d in ("up", "down", "left"))


def table_with(*actions: RAction) -> QTable:
    table = QTable()
    for a in actions:
        table.add(S, a)
    return table


def apply(table: QTable, rule, action: RAction, reward: float, step: float, times: int) -> None:  # type: ignore[no-untyped-def]
    for _ in range(times):
        for s, a, delta in rule(table, S, action, 1.0, reward, step):
            table.set(s, a, table.q(s, a) + delta)


def test_tamer_learns_the_reward_a_person_gives_not_its_sum() -> None:
    tamer, shaping = table_with(UP), table_with(UP)
    apply(tamer, tamer_rule, UP, 10.0, 0.3, 40)
    apply(shaping, additive_rule, UP, 10.0, 0.3, 40)
    assert tamer.q(S, UP) == pytest.approx(10.0, abs=1e-4)  # H models the reward
    assert shaping.q(S, UP) == pytest.approx(120.0)  # shaping adds every judgement up
    apply(tamer, tamer_rule, UP, -10.0, 0.3, 40)  # the person changed their mind
    assert tamer.q(S, UP) == pytest.approx(-10.0, abs=1e-3)


def test_coach_moves_the_policy_towards_a_praised_action_and_away_from_a_blamed_one() -> None:
    table = table_with(UP, DOWN, LEFT)
    changes = coach_rule(table, S, UP, 0.5, 10.0, 0.05)
    assert {a for _, a, _ in changes} == {UP, DOWN, LEFT}  # the whole row: grad log pi
    assert sum(d for _, _, d in changes) == pytest.approx(0.0)
    before = softmax(list(table.row(S).values()))[0]
    apply(table, coach_rule, UP, 10.0, 0.05, 5)
    praised = softmax(list(table.row(S).values()))[0]
    apply(table, coach_rule, UP, -10.0, 0.05, 10)
    blamed = softmax(list(table.row(S).values()))[0]
    assert before == pytest.approx(1 / 3) and praised > 0.6 and blamed < before


def test_an_undo_takes_a_coach_judgement_off_the_whole_row() -> None:
    table = table_with(UP, DOWN)
    table.set(S, DOWN, 2.0)
    shaper = Shaper(alpha=0.05, rule=coach_rule)
    shaper.record_step(0.0, S, UP)
    credit = shaper.apply(table, 1.0, 10.0)
    assert len(credit.changes) == 2 and table.q(S, UP) > 0 > table.q(S, DOWN) - 2.0
    assert credit.given == 10.0 and sorted(c[3] for c in credit.changes) == [0.0, 10.0]
    shaper.undo(table)
    assert table.q(S, UP) == pytest.approx(0.0) and table.q(S, DOWN) == pytest.approx(2.0)


@pytest.mark.parametrize("learner", [TamerLearner(), CoachLearner()], ids=["tamer", "coach"])
def test_the_task_reward_teaches_the_human_reward_learners_nothing(learner) -> None:  # type: ignore[no-untyped-def]
    s2 = RState.of([Atom("close")])
    for _ in range(3):
        learner.learn(Transition(S, UP, 100.0, s2, True, 1))
        learner.end_episode([Transition(S, UP, 100.0, s2, True, 1)])
    assert learner.table.q(S, UP) == 0.0  # rQ-learning would have moved it towards 100
    assert learner.table.experienced(S)  # but the robot knows it tried it
    assert learner.model is None and learner.human_reward_only  # nothing planned
    assert learner.atoms is None or len(learner.atoms) == 0  # nor generalized from it


def test_their_greedy_choice_breaks_ties_at_random_among_what_applies() -> None:
    learner = TamerLearner(table_with(UP, DOWN, LEFT))
    learner.table.set(S, LEFT, -5.0)  # blamed
    rng = np.random.default_rng(0)
    picks = {learner.choose(S, rng, greedy=True, candidates=[UP, DOWN, LEFT]) for _ in range(40)}
    assert picks == {UP, DOWN}
    only_down = learner.choose(S, rng, greedy=True, candidates=[DOWN, LEFT], restrict=True)
    assert only_down == DOWN
    new = RState.of([Atom("new")])
    assert learner.choose(new, rng, greedy=True, candidates=[UP]) is None  # nothing known there
    while_learning = learner.choose(new, rng, candidates=[UP, DOWN])
    assert while_learning in (UP, DOWN) and set(learner.table.actions(new)) == {UP, DOWN}


@pytest.mark.parametrize(
    ("make", "least"),
    [(TamerLearner, 5.0), (lambda **kw: CoachLearner(**{"generalize": True, **kw}), 0.5)],
    ids=["tamer", "coach"],
)
def test_a_linear_model_carries_a_judgement_to_an_r_state_nobody_judged(make, least) -> None:  # type: ignore[no-untyped-def]
    holding = Atom("holding")
    judged, unjudged = RState.of([Atom("far"), holding]), RState.of([Atom("close"), holding])
    learner, tabular = make(), make(generalize=False)
    rng = np.random.default_rng(0)
    for each in (learner, tabular):
        shaper = Shaper(alpha=each.config.alpha, rule=each.feedback_rule)
        for _ in range(5):
            assert each.choose(judged, rng, candidates=[UP, DOWN]) is not None
            shaper.record_step(0.0, judged, UP)
            shaper.apply(each.table, 1.0, 10.0)  # "good" for up while holding
        each.choose(unjudged, rng, candidates=[UP, DOWN])  # the robot comes to a new r-state
    assert learner.value(unjudged, UP) > least > learner.value(unjudged, DOWN)
    picks = {learner.choose(unjudged, rng, greedy=True, candidates=[UP, DOWN]) for _ in range(20)}
    assert picks == {UP}  # judged nowhere here, chosen by what was judged elsewhere
    assert tabular.value(unjudged, UP) == tabular.value(unjudged, DOWN) == 0.0


def test_a_nudge_moves_the_linear_estimate_by_its_delta_and_a_fit_is_a_nudge() -> None:
    model, s = AtomModel(0.5), RState.of([Atom("far"), Atom("holding")])
    model.nudge(s, UP, 3.0)
    assert model.predict(s, UP) == pytest.approx(3.0) and model.known(UP)
    assert model.predict(RState.of([Atom("far")]), UP) == pytest.approx(2.0)  # 2 of 3 features
    assert model.fit(s, UP, 7.0) == pytest.approx(4.0)  # the error before
    assert model.predict(s, UP) == pytest.approx(5.0)  # half way, at rate 0.5


@pytest.mark.parametrize("rule", [tamer_rule, coach_rule], ids=["tamer", "coach"])
def test_a_command_as_advice_is_judged_by_the_learners_rule_and_undone(rule) -> None:  # type: ignore[no-untyped-def]
    """A command credits its r-action the advice in full, by the learner's own rule (what the
    same judgement said of the step would do), and an undo takes it off again."""
    table, judged = table_with(UP, DOWN), table_with(UP, DOWN)
    shaper = Shaper(alpha=0.5, rule=rule)
    credit = shaper.command(table, S, UP, advice=10.0)
    apply(judged, rule, UP, 10.0, 0.5, 1)
    assert table.row(S) == judged.row(S) and table.q(S, UP) > 0
    assert table.entry(S, UP).shown == 1 and credit.changes
    shaper.undo(table)
    assert table.q(S, UP) == 0.0 and table.q(S, DOWN) == 0.0 and table.entry(S, UP).shown == 0
    shaper.command(table, S, UP)  # no advice: shown, nothing valued
    assert table.q(S, UP) == 0.0


def test_tamer_fits_its_linear_model_by_the_credit_weight() -> None:
    table = QTable(generalization=AtomModel(0.5))
    tamer_rule(table, S, UP, 0.5, 10.0, 1.0)
    assert table.generalization is not None
    assert table.generalization.predict(S, UP) == pytest.approx(0.5 * 0.5 * 10.0)


def test_an_unjudged_cell_follows_the_linear_model_as_it_learns() -> None:
    holding = Atom("holding")
    judged, unjudged = RState.of([Atom("far"), holding]), RState.of([Atom("close"), holding])
    learner, rng = TamerLearner(), np.random.default_rng(0)
    learner.choose(unjudged, rng, candidates=[UP, DOWN])  # entered before anything was judged
    shaper = Shaper(alpha=learner.config.alpha, rule=learner.feedback_rule)
    for _ in range(5):
        learner.choose(judged, rng, candidates=[UP, DOWN])
        shaper.record_step(0.0, judged, UP)
        shaper.apply(learner.table, 1.0, 10.0)
    assert learner.value(unjudged, UP) > 5.0 > learner.value(unjudged, DOWN)


def test_coach_samples_its_softmax_and_both_choose_among_what_applies() -> None:
    coach, rng = CoachLearner(table_with(UP, DOWN)), np.random.default_rng(0)
    coach.table.set(S, UP, 5.0)  # pi(up) = 0.993
    picks = [coach.choose(S, rng, candidates=[UP, DOWN]) for _ in range(200)]
    assert picks.count(UP) > 190
    tamer = TamerLearner(table_with(UP, DOWN, LEFT))
    tamer.table.set(S, LEFT, 5.0)  # best valued, but does not apply here
    assert {tamer.choose(S, rng, candidates=[UP, DOWN]) for _ in range(20)} <= {UP, DOWN}
