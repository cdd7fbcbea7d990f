"""The pick-and-place frame: the low-level readings of one step, and their vector form.

Every pick-and-place environment (our kinematic simulator, the Fetch adapter) emits the same
10-number observation, so predicates, experts and policies never know which one they run on.
"""

from __future__ import annotations

from typing import Any

import numpy as np

OBSERVATION_SIZE = 10
"""gripper xyz (0:3), object xyz (3:6), goal xyz (6:9), finger opening in metres (9)."""
TABLE_HEIGHT = 0.42469975
"""z of the block's centre when it rests on the table (Fetch's world frame)."""
GRIPPER_HOME = np.array([1.34193226, 0.74910037, 0.53472286])
"""Where Fetch's gripper starts (its world frame)."""
OBJECT_RANGE = 0.15
"""Objects and goals are drawn within this distance (m, per axis) of the gripper's start."""
GOAL_HEIGHT = 0.45
"""A goal in the air is up to this high (m) above the table."""


def frame_from_observation(obs: np.ndarray, time: float = 0.0) -> dict[str, Any]:
    """The frame (named readings) of a 10-number observation."""
    obs = np.asarray(obs, dtype=float)
    if obs.shape != (OBSERVATION_SIZE,):
        raise ValueError(
            f"a pick-and-place observation has {OBSERVATION_SIZE} numbers, got {obs.shape}"
        )
    return {
        "gripper": obs[0:3],
        "object": obs[3:6],
        "goal": obs[6:9],
        "fingers": float(obs[9]),
        "time": time,
    }


def observation_from_frame(frame: dict[str, Any]) -> np.ndarray:
    """The 10-number observation of a frame (inverse of :func:`frame_from_observation`)."""
    return np.concatenate(
        [frame["gripper"], frame["object"], frame["goal"], [float(frame["fingers"])]]
    ).astype(float)


def sample_task(
    rng: np.random.Generator, gripper: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A random object position on the table and a random reachable goal (in the air half the time).

    Mirrors FetchPickAndPlace's sampling so both simulators pose the same distribution of tasks.
    """
    home = GRIPPER_HOME if gripper is None else np.asarray(gripper)
    while True:
        offset = rng.uniform(-OBJECT_RANGE, OBJECT_RANGE, size=2)
        if np.linalg.norm(offset) >= 0.1:
            break
    obj = np.array([home[0] + offset[0], home[1] + offset[1], TABLE_HEIGHT])
    while True:  # a goal already under the object would be no task at all
        goal = GRIPPER_HOME + rng.uniform(-OBJECT_RANGE, OBJECT_RANGE, size=3)
        goal[2] = TABLE_HEIGHT + (rng.uniform(0, GOAL_HEIGHT) if rng.uniform() < 0.5 else 0.0)
        if np.linalg.norm(goal - obj) > 0.1:
            return obj, goal
