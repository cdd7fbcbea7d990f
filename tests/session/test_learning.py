"""Learning tests on fixed seeds: hd-rl succeeds, RL from scratch lags, runs are deterministic."""

import dataclasses
from collections import Counter
from typing import Any

import numpy as np
import pytest

from teachrl.core.qtable import QTable
from teachrl.core.relational import RState
from teachrl.session.evaluation import EvaluateConfig, Evaluation, evaluate, evaluation_seeds
from teachrl.session.loop import EpisodeReport, TeachingSession
from teachrl.session.training import LearnConfig, first_practice, learn


@pytest.mark.parametrize("seed", [0, 1])
def test_hd_rl_reaches_90_percent_on_unseen_tasks(seed: int) -> None:
    result = learn(LearnConfig(condition="hd-rl", demos=5, episodes=100, seed=seed))
    score = evaluate(
        result.learner.table, result.task, EvaluateConfig(episodes=100, seed=77 + seed)
    )
    assert score.success >= 0.90, score.to_dict()
    assert score.success + score.incomplete + score.failed == pytest.approx(1.0)


def test_demonstrations_give_a_jump_start_over_rl_from_scratch() -> None:
    # The paper's Figure 5: with demonstrations the first episodes already earn far more reward.
    hd_success, rl_success, hd_reward, rl_reward = [], [], [], []
    for seed in (3, 4, 5):
        hd = learn(LearnConfig(condition="hd-rl", demos=5, episodes=20, seed=seed))
        rl = learn(LearnConfig(condition="rl", episodes=20, seed=seed))
        hd_success += [e.success for e in hd.episodes]
        rl_success += [e.success for e in rl.episodes]
        hd_reward += [e.task_reward for e in hd.episodes]
        rl_reward += [e.task_reward for e in rl.episodes]
    assert np.mean(hd_success) > np.mean(rl_success) + 0.2
    assert np.mean(hd_reward) > np.mean(rl_reward) + 50


def test_same_seed_same_table() -> None:
    def table(seed: int) -> QTable:
        return learn(LearnConfig(condition="hd-rl", demos=3, episodes=15, seed=seed)).learner.table

    assert table(5).to_dict() == table(5).to_dict()
    assert table(5).to_dict() != table(6).to_dict()


def test_evaluation_tasks_never_overlap_training_tasks(monkeypatch: pytest.MonkeyPatch) -> None:
    """The tasks a run trains on (the seeds it passes to ``env.reset``, recorded as they are
    passed) are none of the final test's nor the policy snapshots' tasks."""
    import gymnasium as gym

    import teachrl.session.training as training
    from teachrl.session.evaluation import SNAPSHOT_STREAM

    seen: list[int | None] = []

    class Recording(gym.Wrapper):  # type: ignore[type-arg]
        def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
            seen.append(seed)
            return self.env.reset(seed=seed, options=options)

    make_env = training.make_env
    monkeypatch.setattr(training, "make_env", lambda *a, **k: Recording(make_env(*a, **k)))
    for seed in (0, 1):
        seen.clear()
        learn(LearnConfig(condition="hd-s-rl", demos=2, episodes=12, seed=seed))
        trained = {s for s in seen if s is not None}
        assert len(trained) >= 12  # every real and practice episode was seen
        held_out = set(evaluation_seeds(seed, 100)) | set(
            evaluation_seeds(seed, 100, SNAPSHOT_STREAM)
        )
        assert not trained & held_out
        assert not set(evaluation_seeds(seed, 100)) & set(
            evaluation_seeds(seed, 100, SNAPSHOT_STREAM)
        )


def _escape_scores(learning: LearnConfig, tests: list[EvaluateConfig]) -> list[Evaluation]:
    """One run's final policy scored by each test config, on diagnostic stream 7."""
    result = learn(learning)
    return [evaluate(result.learner.table, result.task, t, stream=7) for t in tests]


def test_greedy_policy_gives_up_a_generalized_rule_that_gets_it_nowhere() -> None:
    """After 20 episodes many test r-states were never tried and the greedy policy acts on the
    generalized rule there; where its best r-action leaves the hand standing (resting on the
    block, pushing against the workspace's edge) or brings it back, the next one is taken
    (``LoopConfig.rule_escape``) instead of repeating it until the time limit."""
    scores = _escape_scores(
        LearnConfig(condition="hd-rl", demos=5, episodes=20, seed=1),
        [EvaluateConfig(episodes=100, seed=31, rule_escape=e) for e in (False, True)],
    )
    stuck = [[r for r in s.reports if r.outcome != "success" and r.steps >= 100] for s in scores]
    assert stuck[0], "the rule never got the greedy policy stuck: the test shows nothing"
    assert scores[1].success >= scores[0].success + 0.1
    # Most stuck episodes get out (seed 1: 58 stuck without the escape, 21 with it, since each
    # test task draws its own noise; 60 and 17 before, when they drew from one stream).
    assert len(stuck[1]) < len(stuck[0]) / 2


def _looping_timeouts(evaluation_config: EvaluateConfig, result: Any) -> tuple[float, int]:
    """The greedy policy's success, and its timeouts in which it came into one r-state more
    than eight times (it went round in a loop until the time limit)."""
    entries: Counter[RState] = Counter()
    last: list[RState | None] = [None]
    looped = [0]

    def on_step(session: TeachingSession) -> None:
        if last[0] is not None and session.rstate != last[0]:
            entries[session.rstate] += 1
        last[0] = session.rstate

    def on_episode(report: EpisodeReport) -> None:
        if report.outcome != "success" and report.steps >= 100 and max(entries.values()) > 8:
            looped[0] += 1
        entries.clear()
        last[0] = None

    scores = evaluate(
        result.learner.table, result.task, evaluation_config, on_episode, on_step, stream=7
    )
    return scores.success, looped[0]


def test_greedy_policy_breaks_a_loop_between_learned_r_states() -> None:
    """RL from scratch after 40 episodes has learned, in some r-states, moves that undo each
    other; coming into one r-state a ninth time the policy takes its next-best r-action there
    (``LoopConfig.loop_escape``) instead of going round until the time limit. Judged over
    eight seeds, since per seed it varies: the next-best can lead into another loop (seeds
    0-7: 59 looping timeouts without it, 39 with it; seed 1 gains 15 points, three lose 1)."""
    seeds = range(8)
    runs = [learn(LearnConfig(condition="rl", episodes=40, seed=seed)) for seed in seeds]
    off, on = (
        [
            _looping_timeouts(EvaluateConfig(episodes=100, seed=s, loop_escape=n), r)
            for s, r in zip(seeds, runs, strict=True)
        ]
        for n in (0, 8)
    )
    looped_off, looped_on = sum(x[1] for x in off), sum(x[1] for x in on)
    assert looped_off >= 20, "the policies never went round in a loop: the test shows nothing"
    assert looped_on <= 0.8 * looped_off, (looped_off, looped_on)
    assert np.mean([x[0] for x in on]) >= np.mean([x[0] for x in off])
    with pytest.raises(ValueError):
        EvaluateConfig(loop_escape=-1)


@pytest.mark.parametrize("stand", [False, True])
def test_greedy_policy_gives_up_a_learned_raction_that_leaves_it_standing(stand: bool) -> None:
    """On an arm that never moves (every r-action leaves the robot standing, as a hand
    pressing down on the block does), the greedy policy repeats its best r-action, or with
    ``LoopConfig.stand_escape`` takes the next-best at each decision."""
    import gymnasium as gym

    from teachrl.core.rq import RQConfig, RQLearner
    from teachrl.session.loop import LoopConfig, TeachingSession
    from teachrl.tasks import get_task, make_env

    class Frozen(gym.Wrapper):  # type: ignore[type-arg]
        def reset(self, **kwargs):  # type: ignore[no-untyped-def]
            self.first, info = self.env.reset(**kwargs)
            return self.first, info

        def step(self, action):  # type: ignore[no-untyped-def]
            return self.first, -1.0, False, False, {}

    task = get_task("pickplace")
    env = Frozen(make_env(task, "kinematic"))
    learner = RQLearner(RQConfig(epsilon=0.0, explore_new=0.0))
    loop = LoopConfig(ask_when_unknown=False, loop_escape=8, stand_escape=stand)
    session = TeachingSession(task, env, learner, np.random.default_rng(0), None, loop)
    session.begin(seed=3, learn=False, greedy=True)
    here = session.rstate
    moves = [a for a in session._candidates(here) if task.blend_group(a) is not None][:3]
    assert len(moves) == 3
    for value, action in zip((3.0, 2.0, 1.0), moves, strict=True):
        learner.table.set(here, action, value)
    decided = []
    for _ in range(20):
        report = session.step()
        if not decided or report.step % task.raction_steps == 1:
            decided.append(report.raction)
    assert len(decided) == 4
    assert decided == (moves + moves[:1] if stand else [moves[0]] * 4)


def test_practice_first_learns_in_the_simulator_before_the_first_real_episode() -> None:
    """The first practice is off the robot clock and comes before snapshot 0; a condition
    without simulation and a resumed learner skip it."""
    config = LearnConfig(condition="hd-s-rl", demos=3, episodes=0, seed=2, snapshot_every=1)
    plain = learn(dataclasses.replace(config, practice_first=0.0))
    first = learn(dataclasses.replace(config, practice_first=30.0))
    assert plain.simulation_episodes == 0
    # None, the default, is the task's own.
    assert learn(config).simulation_time >= plain.task.practice_first > 0
    assert first.simulation_time >= 30.0 and first.simulation_episodes >= 1
    assert first.snapshots[0].robot_time == 0.0 and not first.episodes
    assert first.snapshots[0].table.to_dict() != plain.snapshots[0].table.to_dict()
    assert first_practice(dataclasses.replace(config, condition="hd-rl"), plain.task) == 0.0
    assert first_practice(dataclasses.replace(config, practice_first=30.0), plain.task) == 30.0
    resumed = learn(dataclasses.replace(config, practice_first=30.0), learner=first.learner)
    assert resumed.simulation_episodes == 0


def test_a_policy_of_another_task_is_refused_not_scored_zero() -> None:
    """A pick-and-place table given to navigation's evaluation used to time out in every room
    and come back as 0%, with no word of why; it is refused, naming what does not fit."""
    from teachrl.errors import UserError
    from teachrl.tasks import get_task

    table = learn(LearnConfig(episodes=1, demos=1, snapshot_every=0)).learner.table
    with pytest.raises(UserError, match="none of task navigation's"):
        evaluate(table, get_task("navigation"), EvaluateConfig(episodes=1, env="practice"))
    scores = evaluate(table, get_task("pickplace"), EvaluateConfig(episodes=1))
    assert scores.episodes == 1


def test_snapshots_are_taken_before_the_first_episode_every_n_and_after_the_last() -> None:
    result = learn(LearnConfig(condition="hd-rl", demos=1, episodes=5, seed=0, snapshot_every=2))
    assert [s.episode for s in result.snapshots] == [0, 2, 4, 5]
    assert result.snapshots[0].robot_time == 0.0
    assert result.snapshots[-1].robot_time == pytest.approx(
        sum(e.robot_time for e in result.episodes)
    )


def test_a_resumed_learner_is_not_seeded_with_demonstrations_again() -> None:
    config = LearnConfig(condition="hd-rl", demos=1, episodes=1, seed=0)
    first = learn(config)
    assert len(first.demonstrations) == 1
    resumed = learn(config, learner=first.learner)
    assert resumed.demonstrations == [] and resumed.demo_time == 0


def test_evaluation_shares_and_means_count_each_outcome_of_its_episodes() -> None:
    result = learn(LearnConfig(condition="hd-rl", demos=1, episodes=5, seed=0))
    score = evaluate(result.learner.table, result.task, EvaluateConfig(episodes=4))
    outcomes = [r.outcome for r in score.reports]
    assert len(set(outcomes)) > 1  # a mixed test, so the shares can tell the outcomes apart
    for outcome in ("success", "incomplete", "failed"):
        assert getattr(score, outcome) == outcomes.count(outcome) / 4
    assert score.mean_steps == np.mean([r.steps for r in score.reports])
    assert score.mean_robot_time == np.mean([r.robot_time for r in score.reports])


def test_each_evaluation_stream_has_its_own_tasks() -> None:
    streams = [tuple(evaluation_seeds(3, 20, stream)) for stream in (0, 1, 2, 7)]
    assert len(set(streams)) == 4
    assert evaluation_seeds(3, 20, 7) == evaluation_seeds(3, 20, 7)
