"""One robot clock: motion at the teaching speed, and every second the robot waits for a person."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from teachrl.core.relational import Atom
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.core.vocabulary import MeaningKind
from teachrl.session.loop import LEARNING_LOOP, LoopConfig, TeachingSession
from teachrl.session.training import LearnConfig, learn
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import get_task, make_env
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView
from teachrl.teachers.simulated import SimulatedTeacher, SimulatedTeacherConfig

TASK = get_task("pickplace")
VOCAB = load_vocabulary()


class Answering(BaseFeedbackSource):
    """Answers every question with the first option after a stated latency; may pause once."""

    name = "answering"

    def __init__(self, latency: float, pause_at: int | None = None, pause: float = 0.0) -> None:
        self.last_latency: float | None = None
        self.latency = latency
        self.asks = 0
        self.pause_at, self.pause = pause_at, pause

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        if view.step == self.pause_at:
            good = VOCAB.lookup("good")
            assert good is not None and good.kind is MeaningKind.QUALIFIER
            return [FeedbackEvent(view.time, "good", good, self.name, pause=self.pause)]
        return []

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        self.asks += 1
        self.last_latency = self.latency
        return options[0]


def _episode(teacher: BaseFeedbackSource | None, speed: float, seed: int = 3):
    session = TeachingSession(
        TASK,
        make_env(TASK, "kinematic"),
        RQLearner(RQConfig()),
        np.random.default_rng(seed),
        teacher,
        LoopConfig(speed=speed),
    )
    report = session.run_episode(seed=11)
    return session, report


def test_an_answer_with_a_known_latency_adds_exactly_that_to_robot_time() -> None:
    teacher = Answering(latency=1.75)
    session, report = _episode(teacher, speed=0.25)
    assert teacher.asks >= 1
    assert report.waiting_time == pytest.approx(1.75 * teacher.asks)
    assert report.waits == {"answer": pytest.approx(1.75 * teacher.asks)}
    assert report.robot_time == pytest.approx(session.motion_time / 0.25 + 1.75 * teacher.asks)


def test_a_pause_the_teacher_causes_is_robot_time() -> None:
    paused = Answering(latency=0.0, pause_at=2, pause=4.5)
    session, report = _episode(paused, speed=1.0)
    assert report.waits["pause"] == pytest.approx(4.5)
    assert report.robot_time == pytest.approx(session.motion_time + report.waiting_time)


def test_a_real_teachers_wait_is_measured_by_the_wall_clock() -> None:
    import time

    answering: list[float] = []

    class Slow(BaseFeedbackSource):
        def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
            start = time.perf_counter()
            time.sleep(0.05)
            answering.append(time.perf_counter() - start)
            return options[0]

    _, report = _episode(Slow(), speed=1.0)
    asks = report.interventions["asked"]
    assert asks >= 1 and len(answering) == asks
    # The wait is the person's time, measured: no less, and not much more (the call itself).
    assert sum(answering) <= report.waiting_time <= sum(answering) + 0.02 * asks + 0.2


def test_every_condition_is_timed_on_the_same_clock() -> None:
    """RL alone at the teaching speed: the same motion as at full speed, four times the time."""
    slow = learn(LearnConfig(condition="rl", episodes=4, seed=5, teaching_speed=0.25))
    fast = learn(LearnConfig(condition="rl", episodes=4, seed=5, teaching_speed=1.0))
    assert [e.steps for e in slow.episodes] == [e.steps for e in fast.episodes]
    for a, b in zip(slow.episodes, fast.episodes, strict=True):
        assert a.robot_time == pytest.approx(4 * b.robot_time)


def test_the_simulated_teacher_answers_with_a_human_latency() -> None:
    config = SimulatedTeacherConfig()
    teacher = SimulatedTeacher(TASK, np.random.default_rng(0), config, VOCAB)
    env = make_env(TASK, "kinematic")
    obs, _ = env.reset(seed=1)
    frame = TASK.frame(obs, 0.0)
    view = StepView(0, 0, 0.0, frame, TASK.predicates.rstate(frame), None, 0.0)
    options = [a.atom for a in TASK.actions]
    latencies = []
    for _ in range(300):
        teacher.ask(view, options)
        assert teacher.last_latency is not None
        latencies.append(teacher.last_latency)
    median = config.answer_median(len(options))
    assert 1.0 < median < 3.0
    assert np.median(latencies) == pytest.approx(median, rel=0.1)
    assert max(latencies) <= config.max_answer
    # In a learning run the answers' waits are in the episodes' robot time (asking in every
    # unseen r-state, the paper's way: the default asks only where no rule applies, rarely).
    loop = dataclasses.replace(LEARNING_LOOP, ask="unseen")
    result = learn(LearnConfig(condition="hd-rl-fb", episodes=5, seed=1, loop=loop))
    asked = sum(e.interventions.get("asked", 0) for e in result.episodes)
    waited = sum(e.waiting_time for e in result.episodes)
    assert asked > 0 and waited >= asked * 0.5
