"""Algorithm 1: traces into r-state/r-action pairs, merged per decision."""

import itertools

import numpy as np

from teachrl.core.demonstrations import Trace, shown_pairs, tried_episode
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
