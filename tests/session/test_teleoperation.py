"""Demonstrations by keys or console clicks are timed on the robot's own clock."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.core.relational import Atom
from teachrl.core.vocabulary import Meaning, MeaningKind
from teachrl.session.teleoperation import Teleoperation
from teachrl.tasks import get_task, make_env
from teachrl.tasks.base import env_control_period
from teachrl.teachers.protocol import FeedbackEvent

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


class EndsOnSecondStep(gym.Wrapper[Any, Any, Any, Any]):
    """Reports no robot time; its second step ends the episode as ``terminated`` or
    ``truncated`` say, with ``is_success`` False."""

    def __init__(self, env: gym.Env[Any, Any], terminated: bool, truncated: bool) -> None:
        super().__init__(env)
        self.ends, self.steps = (terminated, truncated), 0

    def step(self, action: Any) -> Any:
        obs, reward, _, _, info = self.env.step(action)
        self.steps += 1
        info = {k: v for k, v in info.items() if k != "robot_time"} | {"is_success": False}
        terminated, truncated = self.ends if self.steps == 2 else (False, False)
        return obs, reward, terminated, truncated, info


def teleoperation(terminated: bool, truncated: bool) -> Teleoperation:
    task = get_task("pickplace")
    env = EndsOnSecondStep(make_env(task, "kinematic"), terminated, truncated)
    return Teleoperation(task, env, np.random.default_rng(0), 0, 0.1)


def test_without_a_robot_time_each_step_adds_one_period() -> None:
    """An env that reports no time of its own: the trace advances one period a step."""
    demo = teleoperation(False, False)
    for _ in range(3):
        demo.step(UP)
    assert np.allclose(demo.trace("stopped").times, [0.0, 0.1, 0.2, 0.3])


def test_a_truncated_episode_ends_and_success_is_the_envs_word() -> None:
    """Truncation ends a demonstration as termination does; a termination the env calls
    unsuccessful is kept as a failure."""
    for terminated, truncated in ((False, True), (True, False)):
        demo = teleoperation(terminated, truncated)
        assert not demo.step(UP)
        assert demo.step(UP) and demo.ended
        assert demo.trace("ended").meta["success"] is False


def test_take_steps_on_a_command_and_hands_back_control_words() -> None:
    """A command is one step (``ended`` on the last); ``stop`` and ``undo`` go back to the
    caller; a qualifier or an unknown phrase does nothing."""
    demo = teleoperation(True, False)

    def event(meaning: Meaning | None) -> FeedbackEvent:
        return FeedbackEvent(0.0, "x", meaning, "keyboard")

    command = Meaning("up", MeaningKind.COMMAND, command=UP)
    assert demo.take(event(Meaning("stop", MeaningKind.CONTROL, control="stop"))) == "stop"
    assert demo.take(event(Meaning("good", MeaningKind.QUALIFIER, reward=10.0))) is None
    assert demo.take(event(None)) is None
    assert demo.steps == 0
    assert demo.take(event(command)) == "step"
    assert demo.take(event(command)) == "ended"


def test_a_trace_is_a_copy_that_later_steps_leave_alone() -> None:
    """The console takes the trace while the demonstration may go on: it must not grow."""
    demo = teleoperation(False, False)
    demo.step(UP)
    trace = demo.trace("stopped")
    demo.step(UP)
    assert (len(trace.frames), len(trace.actions), len(trace.times)) == (2, 1, 2)
