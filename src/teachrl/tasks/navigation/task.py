"""The room-exit task as one object the session can drive."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.core.demonstrations import Trace
from teachrl.core.predicates import Frame
from teachrl.core.relational import Atom, RAction
from teachrl.tasks.base import RulesTask
from teachrl.tasks.navigation import predicates as P
from teachrl.tasks.navigation.envs import ANGLES, BEAMS
from teachrl.tasks.navigation.rooms import RoomSource, room_source


class NavigationTask(RulesTask):
    """Exit any room: a differential-drive robot with a 2D laser finds a door and drives out.

    Args:
        rooms: where the environments draw their rooms: a family (``plain``, ``furnished``,
            ``l-shaped``, ``many-doors``), a room file (ir-sim world YAML with ``exits``) or a
            room source; an environment's own ``rooms`` option overrides it.
    """

    rules = P

    name = "navigation"
    predicates = P.PREDICATES
    actions = P.ACTIONS
    observation_size = BEAMS + 8
    """ranges, odometry (3), pose (3), status (2)."""
    outcomes = (
        "Success: the robot's centre is outside the room, past a door, within the time limit; "
        "failed: a collision or the time limit (no episode is incomplete on this task)."
    )
    action_size = 2
    practice_first = 1200.0
    """Chosen on tuning seed 1 (``docs/navigation.md``): HD + S + RL + FB converged at episode
    3.3 on average, against 5.0 with none; 60 and 240 s made it later (13.3 and >= 11.7), as
    practice without a teacher first dithers between near-tied turns in the far r-states and
    recovers only after some 20 practice episodes. A practice episode here costs a tenth of a
    second."""
    replayable = ("irsim",)
    """ir-sim is a function of the reset seed and the actions, and slow enough for snapshots
    to score faster replayed (``benchmarks/bench_scoring.py``); the practice simulator is not."""

    def __init__(self, rooms: str | Path | RoomSource = "plain") -> None:
        if not callable(rooms):
            room_source(rooms)  # a bad family or room file fails now, in one line
        self.rooms = rooms
        self.envs: Mapping[str, Callable[..., gym.Env[Any, Any]]] = {
            "irsim": self._irsim,
            "practice": self._practice,
        }

    @property
    def default_env(self) -> str:
        return "irsim"

    @property
    def simulator(self) -> str:
        return "practice"

    @property
    def robot(self) -> str:
        return "irsim"

    @property
    def vocabulary(self) -> Path:  # type: ignore[override]
        """The navigation vocabulary shipped beside this module."""
        return Path(str(resources.files("teachrl.tasks.navigation") / "vocabulary.en.toml"))

    def _irsim(self, **kwargs: Any) -> gym.Env[Any, Any]:
        from teachrl.tasks.navigation.envs import make_irsim_env

        kwargs.setdefault("rooms", self.rooms)
        return make_irsim_env(**kwargs)

    def _practice(self, **kwargs: Any) -> gym.Env[Any, Any]:
        from teachrl.tasks.navigation.envs import make_practice_env

        kwargs.setdefault("rooms", self.rooms)
        return make_practice_env(**kwargs)

    def frame(self, observation: Any, time: float) -> Frame:
        return {
            "ranges": np.asarray(observation["ranges"], dtype=float),
            "angles": ANGLES,
            "odometry": np.asarray(observation.get("odometry", observation["pose"]), dtype=float),
            "pose": np.asarray(observation["pose"], dtype=float),
            "status": np.asarray(observation["status"]),
            "room": int(np.asarray(observation["room"]).ravel()[0]),
            "time": time,
        }

    def expert(self, frame: Frame) -> Atom:
        from teachrl.tasks.navigation.expert import expert_action

        return expert_action(frame)

    def acceptable(self, frame: Frame) -> frozenset[Atom]:
        from teachrl.tasks.navigation.expert import acceptable_actions

        return acceptable_actions(frame)

    def blend_group(self, action: RAction) -> str | None:
        return P.blend_group(action)

    def lasts(self, action: RAction) -> bool:
        """Driving and turning last until the r-state changes; any other r-action (none of
        the shipped three) would be one step."""
        return P.blend_group(action) is not None

    def demonstrate(
        self, env: gym.Env[Any, Any], count: int, rng: np.random.Generator
    ) -> list[Trace]:
        from teachrl.tasks.navigation.expert import demonstrate

        return demonstrate(env, count, rng, self.frame)

    def draw(self, frame: Frame) -> np.ndarray:
        from teachrl.tasks.navigation.video import draw_frame

        return draw_frame(frame)

    def describe(self, frame: Frame) -> str:
        x, y, th = np.asarray(frame["odometry"], dtype=float)
        door = P.nearest_door(frame)
        if door is not None:
            seen = f"door {door.distance:.1f} m at {np.degrees(door.angle):+.0f}°"
        elif (way := P.glimpse(frame)) is not None:
            # doors_detected heads for a glimpse too: say so, or the r-state names a door
            # the description denies
            bearing = np.degrees(np.arctan2(way[1], way[0]))
            seen = f"a way out glimpsed {np.hypot(*way):.1f} m at {bearing:+.0f}°"
        else:
            seen = "no door seen"
        return (
            f"odometry ({x:.2f}, {y:.2f}) heading {np.degrees(th):+.0f}°  {seen}  "
            f"ahead {P.path_distance(frame):.1f} m"
        )

    def encode_frame(self, frame: Frame) -> np.ndarray:
        return np.concatenate(
            [
                np.asarray(frame["ranges"], dtype=float),
                np.asarray(frame["odometry"], dtype=float),
                np.asarray(frame["pose"], dtype=float),
                np.asarray(frame["status"], dtype=float)[:2],
            ]
        )

    def decode_frame(self, observation: np.ndarray, time: float) -> Frame:
        o = np.asarray(observation, dtype=float)
        return {
            "ranges": o[:BEAMS],
            "angles": ANGLES,
            "odometry": o[BEAMS : BEAMS + 3],
            "pose": o[BEAMS + 3 : BEAMS + 6],
            "status": o[BEAMS + 6 : BEAMS + 8].astype(np.int8),
            "room": 0,
            "time": time,
        }
