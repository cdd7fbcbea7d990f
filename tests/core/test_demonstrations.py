"""Algorithm 1: traces into r-state/r-action pairs, merged per decision."""

import itertools
from dataclasses import dataclass

import numpy as np
import pytest

from teachrl.core.demonstrations import (
    DemonstratorConfig,
    Trace,
    demonstrations,
    shown_pairs,
    tried_episode,
)
from teachrl.core.predicates import Predicate, PredicateSet
from teachrl.core.relational import Atom, RState
from teachrl.tasks import get_task
from teachrl.tasks.pickplace.frame import TABLE_HEIGHT


def frame(g: list[float], fingers: float = 0.1) -> dict[str, object]:
    return {
        "gripper": np.array(g),
        "object": np.array([1.30, 0.75, TABLE_HEIGHT]),
        "goal": np.array([1.30, 0.60, TABLE_HEIGHT]),
        "fingers": fingers,
    }


def test_consecutive_frames_of_one_decision_merge_and_idle_frames_are_skipped() -> None:
    task = get_task("pickplace")
    xs = [1.40, 1.39, 1.38, 1.37, 1.37, 1.36]  # moving back towards the object, one idle frame
    frames = [frame([x, 0.75, TABLE_HEIGHT]) for x in xs]
    actions = [np.array([(b - a) / 0.05, 0.0, 0.0, 1.0]) for a, b in itertools.pairwise(xs)]
    trace = Trace(frames, actions, [0.04 * i for i in range(len(frames))])
    episode = tried_episode(trace, task, gamma=0.9)
    assert [str(t.raction) for t in episode] == ["move(back)"] * len(episode)
    assert len(episode) < len(actions)  # merged while the r-state did not change
    assert sum(t.steps for t in episode) == len(actions)
    first = episode[0]
    assert first.reward == sum(-(0.9**k) for k in range(first.steps))
    assert first.raction in shown_pairs([episode])[first.rstate]


class Line:
    """A one-dimensional task: the r-state is the position ``at(x)``, a nonzero command is
    ``move``, and reaching x = 3 ends the episode with +100."""

    predicates = PredicateSet([Predicate("at", ("X",), lambda f: [(str(f["x"]),)])])

    def abstract_action(self, frame: dict[str, object], command: np.ndarray) -> Atom | None:
        return Atom("move") if command[0] else None

    def task_reward(
        self, frame: dict[str, object], next_frame: dict[str, object]
    ) -> tuple[float, bool]:
        return (100.0, True) if next_frame["x"] >= 3 else (-1.0, False)  # type: ignore[operator]

    def preconditions(self, atom: Atom, state: RState) -> RState:
        return state


def line_trace(xs: list[int]) -> Trace:
    return Trace([{"x": x} for x in xs], [np.array([1.0])] * (len(xs) - 1), [0.0] * len(xs))


def test_a_demonstration_ends_at_the_step_that_ended_its_episode() -> None:
    """The r-step that reaches the goal is terminal, one step long, and leads to the goal's
    r-state; what the person did after it is not part of the episode."""
    episode = tried_episode(line_trace([0, 1, 2, 3, 4]), Line(), gamma=0.9)
    assert [t.terminal for t in episode] == [False, False, True]
    last = episode[-1]
    assert (last.reward, last.steps) == (100.0, 1)
    assert last.next_rstate == RState.of([Atom("at", ("3",))])
    assert episode[0].raction.preconditions == episode[0].rstate  # the task's "If" part


def test_a_trace_checks_its_times_and_measures_from_its_first() -> None:
    """One time per frame; the duration runs from the first frame's time, not from zero."""
    with pytest.raises(ValueError, match="one timestamp per frame"):
        Trace([{"x": 0}, {"x": 1}], [np.array([1.0])], [0.0])
    assert Trace([{"x": 0}, {"x": 1}], [np.array([1.0])], [5.0, 5.5]).duration == 0.5


def test_a_demonstrator_retries_and_keeps_its_last_failed_try() -> None:
    """Each demonstration is tried up to ``tries`` times, stopping at a success; when every
    try fails the last one is kept."""
    calls: list[str] = []

    def once(strategy: str) -> tuple[Trace, bool]:
        calls.append(strategy)
        return line_trace([0, 1]), len(calls) == 2

    traces = demonstrations(once, 3, ["s"], 3, np.random.default_rng(0))
    assert len(traces) == 3
    assert len(calls) == 2 + 3 + 3  # a success on the 2nd try, then two that always fail


def test_a_demonstrators_settings_are_checked() -> None:
    """Mistake and hesitation are probabilities below 1; strategies default to the task's
    own and must be among them."""

    @dataclass(frozen=True)
    class Config(DemonstratorConfig):
        known = ("left", "right")

    assert Config().strategies == ("left", "right")
    for bad in ({"mistake": 1.0}, {"hesitation": 1.0}, {"strategies": ("left", "up")}):
        with pytest.raises(ValueError):
            Config(**bad)  # type: ignore[arg-type]
