"""The controller: a learned policy that the caller's own loop steps acts as ``evaluate`` does."""

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from teachrl.errors import UserError
from teachrl.session.controller import Controller
from teachrl.session.loop import LoopConfig, TeachingSession
from teachrl.session.training import LearnConfig, learn
from teachrl.storage.policies import save_policy
from teachrl.tasks import get_task, make_env


class _Recording(gym.Wrapper[Any, Any, Any, Any]):
    """Keeps every action the loop sends to the environment."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.actions: list[Any] = []

    def step(self, action: Any) -> Any:
        self.actions.append(np.array(action, copy=True))
        return self.env.step(action)


def _drive(
    robot: Controller, env: gym.Env[Any, Any], seed: int
) -> tuple[list[Any], bool, list[str]]:
    """One episode with the caller stepping ``env``: its actions, success and the hows."""
    obs, info = env.reset(seed=seed)
    robot.reset(obs)
    actions, hows, done, success = [], [], False, False
    while not done:
        action = robot.act(obs, info)
        actions.append(np.array(action, copy=True))
        hows.append(robot.how)
        obs, _, terminated, truncated, info = env.step(action)
        done, success = terminated or truncated, bool(info.get("is_success", terminated))
    return actions, success, hows


SHORT_RUNS = {
    "pickplace": LearnConfig(condition="hd-rl", demos=3, episodes=8, seed=2),
    "navigation": LearnConfig(task="navigation", condition="hd-rl", demos=1, episodes=2, seed=0),
}
"""Policies of few episodes: they meet r-states they never tried, so the rule and the escapes
act as well as the table."""


@pytest.fixture(scope="module")
def short_run() -> Any:
    return learn(SHORT_RUNS["pickplace"])


@pytest.mark.parametrize("task_name", list(SHORT_RUNS))
def test_the_controller_takes_the_loops_actions_exactly(task_name: str, short_run: Any) -> None:
    """Stepped by the caller, the controller sends the very actions the loop sends when it
    steps the environment itself, episode after episode (the noise of the primitives drawn
    from one seed in both), and the episodes end alike, on both shipped tasks."""
    run = short_run if task_name == "pickplace" else learn(SHORT_RUNS[task_name])
    task, table = run.task, run.learner.table
    seeds = [11, 12, 13, 14, 15, 16]
    looped = _Recording(make_env(task, None))
    session = TeachingSession(
        task,
        looped,
        Controller(task, table, looped)._session.learner,
        np.random.default_rng(7),
        None,
        LoopConfig(ask_when_unknown=False),
    )
    loop_runs = []
    for seed in seeds:
        looped.actions = []
        report = session.run_episode(seed=seed, learn=False, greedy=True)
        loop_runs.append((looped.actions, report.success))

    env = make_env(task, None)
    robot = Controller(task, table, env, seed=7)
    hows: set[str] = set()
    for seed, (loop_actions, loop_success) in zip(seeds, loop_runs, strict=True):
        actions, success, how = _drive(robot, env, seed)
        hows.update(how)
        assert len(actions) == len(loop_actions)
        assert all(np.array_equal(a, b) for a, b in zip(actions, loop_actions, strict=True))
        assert success == loop_success
    assert {"greedy", "rule"} <= hows, hows  # both ways of acting were exercised
    assert any(success for _, success in loop_runs)


def test_a_policy_file_loads_as_a_controller_with_its_learner(
    short_run: Any, tmp_path: Path
) -> None:
    """``Controller.load`` reads a ``teachrl learn`` file, acts with the learner its condition
    names, and its greedy policy solves tasks in the caller's loop."""
    path = save_policy(tmp_path / "p.json", short_run.learner.table, short_run.task, {})
    env = gym.make("teachrl/PickPlaceKinematic-v0")
    robot = Controller.load(path, env)
    wins = sum(_drive(robot, env, seed)[1] for seed in range(40, 50))
    assert wins >= 6, wins
    tamer = save_policy(
        tmp_path / "t.json", short_run.learner.table, short_run.task, {"condition": "tamer"}
    )
    assert type(Controller.load(tamer, env)._session.learner).__name__ == "TamerLearner"


def test_the_controller_refuses_misuse(short_run: Any) -> None:
    env = make_env(short_run.task, None)
    robot = Controller(short_run.task, short_run.learner.table, env)
    with pytest.raises(RuntimeError, match="call reset"):
        robot.act(env.reset(seed=0)[0])
    with pytest.raises(UserError, match="navigation"):
        Controller(get_task("navigation"), short_run.learner.table, env)
