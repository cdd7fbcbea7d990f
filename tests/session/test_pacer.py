"""The wall pacer: live teaching holds the robot clock to the wall clock."""

from __future__ import annotations

import time

import numpy as np

from teachrl.core.rq import RQLearner
from teachrl.session.loop import LoopConfig, TeachingSession, WallPacer
from teachrl.tasks import get_task, make_env


def _session(speed: float) -> TeachingSession:
    task = get_task("pickplace")
    env = make_env(task, "kinematic", max_episode_steps=10)
    return TeachingSession(
        task, env, RQLearner(), np.random.default_rng(0), config=LoopConfig(speed=speed)
    )


def test_an_episode_paced_takes_its_robot_time_in_wall_time() -> None:
    session = _session(speed=1.0)  # 10 steps of 0.04 s: 0.4 s of robot time
    started = time.monotonic()
    report = session.run_episode(seed=1, pace=WallPacer())
    wall = time.monotonic() - started
    assert abs(report.robot_time - 0.4) < 1e-6
    assert 0.35 < wall < 1.5
    unpaced = time.monotonic()
    session.run_episode(seed=2)
    assert time.monotonic() - unpaced < 0.3


def test_waits_count_and_falling_behind_starts_over() -> None:
    session = _session(speed=1.0)
    session.begin(seed=3)
    pacer = WallPacer(slack=0.2)
    assert pacer.delay(session) == 0.0
    session.add_wait(0.3, "pause")  # robot time goes on while the robot stands still
    assert 0.25 < pacer.delay(session) <= 0.3
    time.sleep(0.6)  # far behind: no rush to catch up
    assert pacer.delay(session) == 0.0
    session.step()
    assert 0.0 < pacer.delay(session) <= 0.04 + 1e-6
