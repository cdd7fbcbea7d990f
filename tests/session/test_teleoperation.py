"""Demonstrations by keys or console clicks are timed on the robot's own clock."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.core.relational import Atom
from teachrl.session.teleoperation import Teleoperation
from teachrl.tasks import get_task, make_env
from teachrl.tasks.base import env_control_period

UP = Atom("move", ("up",))


class SlowSteps(gym.Wrapper[Any, Any, Any, Any]):
    """Every primitive takes three control periods, as a long move does on Fetch."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.periods = 0

    def reset(self, **kwargs: Any) -> Any:
        self.periods = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.periods += 3
        return obs, reward, terminated, truncated, {**info, "robot_time": self.periods * 0.04}


def test_a_demonstrations_times_are_the_robots_motion_time() -> None:
    task = get_task("pickplace")
    env = SlowSteps(make_env(task, "kinematic"))
    demo = Teleoperation(task, env, np.random.default_rng(0), 0, 0.04)
    for _ in range(3):
        demo.step(UP)
    assert np.allclose(demo.trace("stopped").times, [0.0, 0.12, 0.24, 0.36])


def test_without_a_time_of_its_own_a_step_is_the_loops_period() -> None:
    # The loop's period, not a fixed 0.04 s: an env that says only its frame rate (10/s).
    class Plain(gym.Env[Any, Any]):
        metadata = {"render_fps": 10}

    assert env_control_period(Plain()) == 0.1  # type: ignore[arg-type]
    task = get_task("pickplace")
    env = make_env(task, "kinematic")
    assert env_control_period(env) == 0.04


def test_a_persons_demonstration_keeps_how_long_they_held_the_robot() -> None:
    """The robot waits while the person decides on each key: the trace keeps those seconds,
    and on the robot clock the demonstration costs them, not only its motion."""
    from teachrl.experiments.metrics import demonstrations_on_robot_clock, on_robot_clock

    now = [100.0]
    task = get_task("pickplace")
    demo = Teleoperation(
        task, make_env(task, "kinematic"), np.random.default_rng(0), 0, 0.04, clock=lambda: now[0]
    )
    for _ in range(3):
        now[0] += 2.5  # two and a half seconds to choose each key
        demo.step(UP)
    trace = demo.trace("stopped")
    assert trace.meta["person_time"] == 7.5
    assert on_robot_clock(trace.duration) < 7.5  # 0.12 s of motion, 0.48 s at the teaching speed
    assert demonstrations_on_robot_clock([trace]) == 7.5
    # A quick person cannot make the robot faster than it moves at the teaching speed.
    trace.meta["person_time"] = 0.01
    assert demonstrations_on_robot_clock([trace]) == on_robot_clock(trace.duration)
