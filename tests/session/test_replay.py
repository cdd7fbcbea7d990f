"""Snapshots scored with earlier snapshots' episodes replayed score exactly as simulated, and
an evaluation task's primitive noise is its own."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from teachrl.session.evaluation import (
    SNAPSHOT_STREAM,
    EvaluateConfig,
    evaluate,
    replayable,
    score_snapshots,
    task_rng,
)
from teachrl.session.replay import ReplayEnv
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks import get_task, make_env


class Counter(gym.Env[np.ndarray, np.ndarray]):
    """A deterministic toy: the state is the seed plus the sum of the actions; counts steps."""

    observation_space = gym.spaces.Box(-1e9, 1e9, shape=(1,))
    action_space = gym.spaces.Box(-1, 1, shape=(1,))

    def __init__(self) -> None:
        self.x = 0.0
        self.steps = 0
        self.resets = 0

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        self.x, self.resets = float(seed or 0), self.resets + 1
        return np.array([self.x]), {"start": self.x}

    def step(self, action: Any) -> Any:
        self.steps += 1
        self.x += float(np.asarray(action)[0])
        return np.array([self.x]), -1.0, self.x > 3, False, {"x": self.x}


def _episode(env: gym.Env[Any, Any], seed: int, actions: list[float]) -> list[Any]:
    answers: list[Any] = [env.reset(seed=seed)[0].tolist()]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array([a]))
        answers.append((obs.tolist(), reward, terminated, truncated, info))
    return answers


def test_a_known_action_sequence_is_answered_from_memory() -> None:
    inner = Counter()
    env = ReplayEnv(inner)
    first = _episode(env, 5, [0.5, 0.25, 1.0])
    assert inner.steps == 3
    again = _episode(env, 5, [0.5, 0.25, 1.0])
    assert again == first and inner.steps == 3  # nothing simulated
    assert (env.hits, env.steps) == (3, 6)


def test_a_new_branch_brings_the_real_environment_to_its_point_first() -> None:
    inner = Counter()
    env = ReplayEnv(inner)
    _episode(env, 1, [0.5, 0.25, 1.0])
    branch = _episode(env, 1, [0.5, 0.25, -1.0, 0.5])
    # the real env was reset and sent the two known actions before the new one
    assert branch == _episode(Counter(), 1, [0.5, 0.25, -1.0, 0.5])
    assert inner.steps == 3 + 2 + 2
    # both branches are kept: the first replays from memory again
    before = inner.steps
    assert _episode(env, 1, [0.5, 0.25, 1.0]) == _episode(Counter(), 1, [0.5, 0.25, 1.0])
    assert inner.steps == before
    # another seed is another tree
    assert _episode(env, 2, [0.5])[1][0] == [2.5]


def test_an_answer_from_memory_is_a_copy() -> None:
    env = ReplayEnv(Counter())
    _episode(env, 0, [0.5])
    env.reset(seed=0)
    obs, *_, info = env.step(np.array([0.5]))
    obs[0], info["x"] = 99.0, 99.0  # a caller that changes what it was given
    env.reset(seed=0)
    obs, *_, info = env.step(np.array([0.5]))
    assert obs[0] == 0.5 and info["x"] == 0.5


def test_replay_refuses_a_reset_it_could_not_repeat() -> None:
    env = ReplayEnv(Counter())
    with pytest.raises(ValueError):
        env.reset()
    with pytest.raises(ValueError):
        env.reset(seed=1, options={"object": [0, 0, 0]})


def test_each_evaluation_task_draws_its_own_noise() -> None:
    """Task i's noise does not depend on what the tasks before it drew (so a task plays the
    same whatever a policy did on the others), and differs from task to task and from seed to
    seed."""
    draws = [task_rng(3, i).random(4).tolist() for i in range(3)]
    assert draws == [task_rng(3, i).random(4).tolist() for i in range(3)]
    assert len({tuple(d) for d in draws}) == 3
    assert task_rng(4, 0).random(4).tolist() != draws[0]


def test_a_tasks_episode_does_not_depend_on_the_tasks_before_it() -> None:
    """The same policy on 6 tasks, and on the first 3: each of those 3 plays alike."""
    run = learn(LearnConfig(condition="hd-rl", demos=5, episodes=3, seed=2))
    task = run.task
    six = evaluate(run.learner.table, task, EvaluateConfig(episodes=6, seed=4))
    three = evaluate(run.learner.table, task, EvaluateConfig(episodes=3, seed=4))
    assert [r.steps for r in three.reports] == [r.steps for r in six.reports[:3]]
    assert [r.robot_time for r in three.reports] == [r.robot_time for r in six.reports[:3]]


@pytest.mark.parametrize(
    ("task_name", "env_name", "episodes", "tasks"),
    [("pickplace", "fetch", 12, 6), ("navigation", "irsim", 4, 4)],
)
def test_replayed_snapshots_score_exactly_as_simulated(
    task_name: str, env_name: str, episodes: int, tasks: int
) -> None:
    """Every environment a shipped task declares replayable: the same rows with and without
    replay, some of them answered from memory (how many: ``benchmarks/bench_scoring.py``)."""
    task = get_task(task_name)
    assert env_name in task.replayable
    run = learn(
        LearnConfig(
            task=task_name, condition="hd-rl", demos=3, episodes=episodes, seed=1, env=env_name,
            snapshot_every=2,
        )
    )  # fmt: skip
    config = EvaluateConfig(env=env_name, episodes=tasks, seed=1)
    assert replayable(run.task, config)
    plain, env = make_env(run.task, env_name), ReplayEnv(make_env(run.task, env_name))
    try:
        simulated = score_snapshots(run.snapshots, run.task, config, env=plain)
        replayed = score_snapshots(run.snapshots, run.task, config, env=env)
    finally:
        plain.close()
        env.close()
    assert replayed == simulated
    assert len(simulated) == episodes // 2 + 1
    assert env.hits > 0

    # and episode by episode: steps, rewards and outcomes, not only the shares
    def played(score: Any) -> list[tuple[Any, ...]]:
        return [(r.steps, r.reward, r.task_reward, r.outcome, r.robot_time) for r in score.reports]

    replay_env, plain_env = ReplayEnv(make_env(run.task, env_name)), make_env(run.task, env_name)
    try:
        for snapshot in run.snapshots[-1:] * 2:
            alike = [
                played(evaluate(snapshot.table, run.task, config, stream=SNAPSHOT_STREAM, env=e))
                for e in (replay_env, plain_env)
            ]
            assert alike[0] == alike[1]
    finally:
        replay_env.close()
        plain_env.close()
    assert replay_env.hits >= replay_env.steps / 2  # the repeated snapshots came from memory


def test_only_declared_environments_are_replayed() -> None:
    task = get_task("pickplace")
    assert not replayable(task, EvaluateConfig(env="kinematic"))
    assert replayable(task, EvaluateConfig(env="fetch"))
    assert not replayable(get_task("navigation"), EvaluateConfig(env="practice"))
