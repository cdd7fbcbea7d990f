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
    # At a tenth of full speed a step is 0.4 robot s: far more than the step's own wall time,
    # even on a loaded machine (at full speed, 0.04 s, a slow first step left nothing to wait).
    session = _session(speed=0.1)
    session.begin(seed=3)
    pacer = WallPacer(slack=0.2)
    assert pacer.delay(session) == 0.0
    session.add_wait(0.3, "pause")  # robot time goes on while the robot stands still
    assert 0.25 < pacer.delay(session) <= 0.3
    time.sleep(0.6)  # far behind: no rush to catch up
    assert pacer.delay(session) == 0.0
    session.step()
    assert 0.2 < pacer.delay(session) <= 0.4 + 1e-6


def test_qualifiers_are_taken_between_steps_and_commands_wait() -> None:
    from teachrl.storage.vocabulary import load_vocabulary
    from teachrl.teachers.console import ConsoleTeacher

    task = get_task("pickplace")
    teacher = ConsoleTeacher(load_vocabulary(), ask_timeout=0.01)
    env = make_env(task, "kinematic", max_episode_steps=30)
    session = TeachingSession(task, env, RQLearner(), np.random.default_rng(0), teacher)
    session.begin(seed=4)
    for _ in range(3):
        session.step()
    steps, table = session.report().steps, session.learner.table
    before = {(s, a): table.q(s, a) for s in table.states() for a in table.actions(s)}
    assert session.feedback() is None  # nothing given
    teacher.say("excellent", "button")
    report = session.feedback()
    assert report is not None and report.how == "feedback" and report.raction is None
    assert report.credits and report.reward_user > 0
    assert session.report().steps == steps  # no motion
    after = {k: table.q(*k) for k in before}
    assert after != before  # credited to the steps before it
    teacher.say("up", "button")
    assert session.feedback() is None and session.has_pending
    following = session.step()
    assert following.how == "commanded" and not following.refused  # acted on at the next step
    assert [e.text for e in following.events] == ["up"] and not session.has_pending
