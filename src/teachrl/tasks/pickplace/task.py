"""The pick-and-place task of the paper's experiments, as one object the session can drive."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.core.blending import combine
from teachrl.core.demonstrations import Trace, TrackedMotion
from teachrl.core.predicates import Frame
from teachrl.core.relational import Atom, RAction
from teachrl.tasks.base import Benchmark, DrawnView, LiveView, Outcome, RulesTask
from teachrl.tasks.pickplace import mocap
from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.expert import expert_action
from teachrl.tasks.pickplace.frame import (
    OBSERVATION_SIZE,
    frame_from_observation,
    observation_from_frame,
)


def make_kinematic(**kwargs: Any) -> gym.Env[np.ndarray, np.ndarray]:
    """Our kinematic simulator (the cheap one)."""
    from teachrl.tasks.pickplace.kinematic import KinematicPickPlaceEnv

    return KinematicPickPlaceEnv(**kwargs)


def make_fetch(**kwargs: Any) -> gym.Env[np.ndarray, np.ndarray]:
    """gymnasium-robotics' FetchPickAndPlace behind the pick-and-place adapter (the robot)."""
    from teachrl.tasks.pickplace.fetch import make_fetch_env

    return make_fetch_env(**kwargs)


def make_goal_fetch(**kwargs: Any) -> gym.Env[Any, Any]:
    """FetchPickAndPlace-v4 itself (no adapter), for the library baselines."""
    from teachrl.tasks.pickplace.fetch import make_goal_env

    return make_goal_env(**kwargs)


class PickPlaceTracker:
    """Classifies a pick-and-place episode: did the gripper reach the object, then the goal?"""

    def __init__(self) -> None:
        self.reached_object = False
        self.reached_goal = False

    def observe(self, frame: Frame) -> None:
        """Record one frame."""
        g = np.asarray(frame["gripper"])
        if np.all(np.abs(g - np.asarray(frame["object"])) < 0.03):
            self.reached_object = True
        if self.reached_object and np.linalg.norm(g - np.asarray(frame["goal"])) < 0.05:
            self.reached_goal = True

    def outcome(self, success: bool) -> Outcome:
        """The outcome once the episode is over."""
        return Outcome(success, self.reached_object or success, self.reached_goal or success)


class PickPlaceTask(RulesTask):
    """Pick a block from a random place and put it at a random reachable goal."""

    rules = P

    name = "pickplace"
    predicates = P.PREDICATES
    actions = P.ACTIONS
    envs: Mapping[str, Callable[..., gym.Env[Any, Any]]] = {
        "kinematic": make_kinematic,
        "fetch": make_fetch,
    }
    benchmarks: Mapping[str, Benchmark] = {
        "fetch": Benchmark("FetchPickAndPlace-v4", "FetchPickAndPlace-v1", make_goal_fetch),
    }
    """The standard environment behind each robot environment (``teachrl experiment peers``)."""
    outcomes = (
        "Success: the object is placed at its goal; incomplete: the gripper reached the object "
        "and the goal but the object was not placed (not grasped, or dropped); failed: it did "
        "not reach them."
    )
    paper_figures = True
    """The paper's experiment (section 4) is pick-and-place."""
    practice_first = 240.0
    """Chosen on tuning seed 1 (``docs/experiments.md``): on Fetch, HD + S + RL + FB converged
    at episode 3.3 on average instead of 30.0 (60 s of practice: 11.7)."""
    replayable = ("fetch",)
    """Fetch is a function of the reset seed and the actions (it resets MuJoCo's data whole),
    and slow: replayed, its snapshots score 1.7x faster (``benchmarks/bench_scoring.py``).
    The kinematic simulator is deterministic too, but as cheap as the replay's bookkeeping."""

    observation_size = OBSERVATION_SIZE
    action_size = 4

    def __init__(self, expert_strategy: str = "largest-first") -> None:
        self.expert_strategy = expert_strategy

    def frame(self, observation: Any, time: float) -> Frame:
        return frame_from_observation(observation, time)

    def expert(self, frame: Frame) -> Atom:
        return expert_action(dict(frame), self.expert_strategy)

    def blend_group(self, action: RAction) -> str | None:
        return P.blend_group(action)

    def lasts(self, action: RAction) -> bool:
        """The six moves last until the r-state changes; grasp and release are one step."""
        return P.blend_group(action) is not None

    def blend(self, primitives: Sequence[np.ndarray], weights: Sequence[float]) -> np.ndarray:
        """Moves combine; the gripper command is the best action's (it is never blended)."""
        command = combine(primitives, weights)
        command[3] = primitives[0][3]
        return np.clip(command, -1.0, 1.0)

    def demonstrate(
        self, env: gym.Env[Any, Any], count: int, rng: np.random.Generator
    ) -> list[Trace]:
        from teachrl.tasks.pickplace.expert import demonstrate

        return demonstrate(env, count, rng)

    def draw(self, frame: Frame) -> np.ndarray:
        from teachrl.tasks.pickplace.video import draw_frame

        return draw_frame(frame)

    def video_options(self, env: str) -> dict[str, Any]:
        """Fetch renders itself offscreen (MuJoCo's GL back end, a closer camera)."""
        if env != "fetch":
            return {}
        from teachrl.tasks.pickplace.video import FETCH_CAMERA, choose_gl_backend

        choose_gl_backend()
        return {"render_mode": "rgb_array", "default_camera_config": FETCH_CAMERA}

    def live_view(self, env: gym.Env[Any, Any], height: int) -> LiveView:
        """Fetch: MuJoCo's offscreen render, from copies of its state; the kinematic simulator:
        its frames drawn, ``height`` pixels high."""
        if env.render_mode == "rgb_array" and env.has_wrapper_attr("on_view"):
            from teachrl.tasks.pickplace.video import FetchView

            return FetchView(env, height)
        from teachrl.tasks.pickplace.video import draw_frame

        return DrawnView(lambda frame: draw_frame(frame, height))

    def encode_frame(self, frame: Frame) -> np.ndarray:
        return observation_from_frame(dict(frame))

    def decode_frame(self, observation: np.ndarray, time: float) -> Frame:
        return frame_from_observation(observation, time)

    mocap_points = mocap.POINTS
    mocap_flags = mocap.FLAGS

    def from_mocap(self, motion: TrackedMotion) -> Trace:
        """A person's hand, the object and the goal, tracked: see :mod:`.mocap`."""
        return mocap.mocap_trace(motion.times, motion.points, motion.flags, motion.meta)

    def outcome_tracker(self) -> PickPlaceTracker:
        return PickPlaceTracker()

    def describe(self, frame: Frame) -> str:
        g, o, goal = (np.asarray(frame[k]) for k in ("gripper", "object", "goal"))
        grip = "holding" if P.is_holding(frame) else ("open" if P.gripper_open(frame) else "closed")
        return (
            f"gripper {np.round(g, 3).tolist()} ({grip})  object {np.round(o, 3).tolist()}  "
            f"goal {np.round(goal, 3).tolist()}"
        )
