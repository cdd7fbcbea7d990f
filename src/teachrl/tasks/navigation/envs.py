"""The room-exit environments: ir-sim as the robot, our ray caster as the practice simulator.

Both bases take a (v, w) command in [-1, 1]^2 (scaled to :data:`V_MAX`, :data:`W_MAX`) and
return the same raw observation; each further concern is one wrapper, as the pick-and-place
Fetch adapter does:

- :class:`IrSimRoomEnv` (the robot): the room built as an ir-sim world, a differential-drive disc
  with a 360° ``lidar2d`` (:data:`BEAMS` beams, :data:`RANGE_MAX` m), laser noise and motion
  noise on by default; :class:`PracticeRoomEnv` (the paper's S): the same room and laser by
  :func:`~teachrl.tasks.navigation.geometry.cast_rays`, unicycle motion without dynamics, and
  ir-sim's own noise models of the laser and the motion (on by default, as on the robot);
- :class:`Odometry`: the pose the robot believes, integrated from its commands (drifting from
  the true pose under motion noise), what a real base reports;
- :class:`RoomExitOutcome`: R_task (+100 out of the room, -100 on a collision, -1 a step),
  the end of the episode and ``is_success``;
- gymnasium's ``TimeLimit``.

The raw observation carries the ground truth (the true pose, the room's key, whether the robot
touched something or is out): reward, success and the expert use it, never a predicate.
"""

from __future__ import annotations

import contextlib
import io
import logging
import tempfile
import zlib
from collections import OrderedDict
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from teachrl.errors import require
from teachrl.tasks.navigation.geometry import cast_rays, wrap_angle
from teachrl.tasks.navigation.rooms import ROBOT_RADIUS, Room, RoomSource, room_source

BEAMS = 181
"""Laser beams over the full circle (2° apart; the first and last both point backwards)."""
RANGE_MAX = 20.0
"""Laser range (m): a beam that meets nothing within it reads RANGE_MAX."""
ANGLES = np.linspace(-np.pi, np.pi, BEAMS)
"""Beam angles relative to the heading, from behind on the right round to behind on the left."""
V_MAX = 0.8
"""Linear speed (m/s) of a command of 1."""
W_MAX = 1.5
"""Turning rate (rad/s) of a command of 1."""
SIM_STEP = 0.1
"""ir-sim's step_time (s)."""
SUBSTEPS = 3
"""Simulator steps per environment step: the robot decides every 0.3 s, so that an exit takes
some 40 decisions (at 0.1 s, 120: the discount would all but hide the goal)."""
STEP_TIME = SIM_STEP * SUBSTEPS
"""Robot seconds per environment step (the control period)."""
LASER_STD = 0.03
"""Range noise (m, standard deviation) of the robot's laser."""
LASER_ANGLE_STD = 0.003
"""Beam direction noise (rad) of the robot's laser."""
MOTION_ALPHA = (0.05, 0.0, 0.0, 0.05)
"""ir-sim's velocity noise: linear and angular standard deviations per unit of command."""
MAX_STEPS = 150
"""Longest episode in steps (45 s of robot time)."""
SUCCESS_REWARD, COLLISION_REWARD, STEP_REWARD = 100.0, -100.0, -1.0

_ROOMS: OrderedDict[int, Room] = OrderedDict()
_KEEP = 256
FAR = 1e4
"""Bound (m) of positions in the observation space."""


def register_room(room: Room) -> int:
    """Keep ``room`` under a key the observation carries (the frame looks the room up): the
    checksum of its geometry, so that the same room always has the same key."""
    parts = [room.walls, room.exits, room.start, *room.furniture]
    key = zlib.crc32(b"".join(np.ascontiguousarray(p, dtype=float).tobytes() for p in parts))
    _ROOMS[key] = room
    _ROOMS.move_to_end(key)
    while len(_ROOMS) > _KEEP:
        _ROOMS.popitem(last=False)
    return key


def room_of(key: float | int) -> Room:
    """The room registered under ``key``."""
    return _ROOMS[int(key)]


def raw_space() -> spaces.Dict:
    """The observation both bases return."""
    return spaces.Dict(
        {
            "ranges": spaces.Box(0.0, RANGE_MAX, (BEAMS,), np.float32),
            "pose": spaces.Box(-FAR, FAR, (3,), np.float64),
            "room": spaces.Box(0, 2**62, (1,), np.int64),
            "status": spaces.MultiBinary(2),
        }
    )


def command_velocity(action: np.ndarray) -> tuple[float, float]:
    """(v m/s, w rad/s) of a command in [-1, 1]^2."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    return float(a[0]) * V_MAX, float(a[1]) * W_MAX


class _RoomEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """What both bases share: rooms from a source, which noise is on, spaces and the
    observation."""

    metadata = {"render_modes": [], "render_fps": int(1 / STEP_TIME)}
    control_period = STEP_TIME

    def __init__(
        self,
        rooms: str | Path | RoomSource = "plain",
        laser_noise: bool = True,
        motion_noise: bool = True,
    ) -> None:
        self.rooms = rooms if callable(rooms) else room_source(rooms)
        self.laser_noise, self.motion_noise = laser_noise, motion_noise
        self.observation_space = raw_space()
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.room: Room | None = None
        self._key = 0
        self._pose = np.zeros(3)
        self._collided = False

    def _new_room(self, seed: int | None, options: dict[str, Any] | None) -> Room:
        super().reset(seed=seed)
        room = (options or {}).get("room") or self.rooms(self.np_random)
        self.room = room
        self._key = register_room(room)
        self._collided = False
        return room

    def _observation(self, ranges: np.ndarray) -> dict[str, np.ndarray]:
        assert self.room is not None
        outside = self.room.outside(self._pose[:2])
        return {
            "ranges": np.clip(ranges, 0.0, RANGE_MAX).astype(np.float32),
            "pose": self._pose.astype(np.float64),
            "room": np.array([self._key], dtype=np.int64),
            "status": np.array([self._collided, outside], dtype=np.int8),
        }


def cast_scan(room: Room, pose: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """The laser's ranges from ``pose`` in ``room`` by ray casting; with ``rng``, noisy as
    ir-sim's ``lidar2d`` is (each beam's direction off by :data:`LASER_ANGLE_STD`, each range
    that hits something off by :data:`LASER_STD`)."""
    angles = ANGLES + pose[2]
    if rng is not None:
        angles = angles + rng.normal(0.0, LASER_ANGLE_STD, len(ANGLES))
    ranges = cast_rays(pose[:2], angles, room.obstacles, RANGE_MAX)
    if rng is not None:
        hit = ranges < RANGE_MAX
        ranges[hit] += rng.normal(0.0, LASER_STD, int(hit.sum()))
    return np.clip(ranges, 0.0, RANGE_MAX)


def noisy_velocity(v: float, w: float, rng: np.random.Generator) -> tuple[float, float]:
    """The (v, w) that a command of (v, w) gets under ir-sim's velocity noise model
    (:data:`MOTION_ALPHA`: standard deviations that grow with the commanded speeds)."""
    a = MOTION_ALPHA
    return (
        v + float(rng.normal(0.0, np.sqrt(a[0] * v * v + a[1] * w * w))),
        w + float(rng.normal(0.0, np.sqrt(a[2] * v * v + a[3] * w * w))),
    )


class PracticeRoomEnv(_RoomEnv):
    """The cheap practice simulator: ray casting on the room, motion without dynamics.

    The noise is the robot's (ir-sim's models with the robot's settings, drawn from the
    environment's own generator), so that practice meets what the noisy robot meets (without
    it, practice did not carry to the robot: docs/navigation.md). ``laser_noise=False,
    motion_noise=False`` gives the exact model.
    """

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        room = self._new_room(seed, options)
        self._pose = room.start.astype(float).copy()
        return self._observation(self._scan()), {}

    def _scan(self) -> np.ndarray:
        assert self.room is not None
        return cast_scan(self.room, self._pose, self.np_random if self.laser_noise else None)

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        assert self.room is not None
        command = command_velocity(action)
        for _ in range(SUBSTEPS):
            if self._collided:
                break
            v, w = noisy_velocity(*command, self.np_random) if self.motion_noise else command
            x, y, th = self._pose
            moved = np.array(
                [x + v * np.cos(th) * SIM_STEP, y + v * np.sin(th) * SIM_STEP, th + w * SIM_STEP]
            )
            moved[2] = float(wrap_angle(moved[2]))
            if self.room.collides(moved[:2], ROBOT_RADIUS):
                self._collided = True  # ir-sim's "stop" mode: the robot halts where it touched
            else:
                self._pose = moved
        return self._observation(self._scan()), 0.0, False, False, {}


class IrSimRoomEnv(_RoomEnv):
    """ir-sim's differential-drive robot with a 2D laser in the room (the robot).

    Each reset writes the room as an ir-sim world (YAML, :func:`~teachrl.tasks.navigation.rooms.
    irsim_world`) and builds a headless ir-sim environment from it (about 12 ms).
    """

    def __init__(
        self,
        rooms: str | Path | RoomSource = "plain",
        laser_noise: bool = True,
        motion_noise: bool = True,
    ) -> None:
        super().__init__(rooms, laser_noise, motion_noise)
        with _quiet():  # ir-sim reports each matplotlib back end it cannot load, at import
            self.irsim: Any = require("irsim", "nav")
        self._dir = tempfile.TemporaryDirectory(prefix="teachrl-rooms-")
        self._sim: Any = None
        self._action = np.zeros((2, 1))

    def robot_config(self) -> dict[str, Any]:
        """The ir-sim robot: a disc with a 360° lidar, noisy as configured."""
        return {
            "kinematics": {
                "name": "diff",
                "noise": self.motion_noise,
                "alpha": list(MOTION_ALPHA),
            },
            "shape": {"name": "circle", "radius": ROBOT_RADIUS},
            "vel_min": [-V_MAX, -W_MAX],
            "vel_max": [V_MAX, W_MAX],
            "acce": [1000.0, 1000.0],
            "step_time": SIM_STEP,
            "sensors": [
                {
                    "name": "lidar2d",
                    "range_min": 0.02,
                    "range_max": RANGE_MAX,
                    "angle_range": 2 * np.pi,
                    "number": BEAMS,
                    "noise": self.laser_noise,
                    "std": LASER_STD,
                    "angle_std": LASER_ANGLE_STD,
                }
            ],
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        import yaml

        room = self._new_room(seed, options)
        path = Path(self._dir.name) / "room.yaml"
        path.write_text(yaml.safe_dump(_plain(_world(room, self.robot_config()))), "utf-8")
        self._close_sim()
        seed_sim = int(self.np_random.integers(2**31))
        with _quiet():
            self._sim = self.irsim.make(
                str(path), display=False, headless=True, log_level="ERROR", seed=seed_sim
            )
        self._pose = np.asarray(self._sim.robot.state, dtype=float).ravel()[:3].copy()
        return self._observation(self._ranges()), {}

    def _ranges(self) -> np.ndarray:
        return np.asarray(self._sim.get_lidar_scan()["ranges"], dtype=float)

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        v, w = command_velocity(action)
        self._action[0, 0], self._action[1, 0] = v, w
        robot = self._sim.robot
        for _ in range(SUBSTEPS):
            self._sim.step(self._action)
            self._collided = self._collided or bool(robot.collision)
        self._pose = np.asarray(robot.state, dtype=float).ravel()[:3].copy()
        return self._observation(self._ranges()), 0.0, False, False, {}

    def _close_sim(self) -> None:
        if self._sim is not None:
            with _quiet(), contextlib.suppress(Exception):
                self._sim.end(ending_time=0.0)
            self._sim = None

    def close(self) -> None:
        self._close_sim()
        self._dir.cleanup()


def _world(room: Room, robot: dict[str, Any]) -> dict[str, Any]:
    from teachrl.tasks.navigation.rooms import irsim_world

    return irsim_world(room, robot)


def _plain(value: Any) -> Any:
    """numpy scalars and booleans as plain Python, for yaml.safe_dump."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@contextlib.contextmanager
def _quiet() -> Any:
    """ir-sim prints its matplotlib back-end attempts and logs the state dimension of a ``diff``
    robot on every build: noise for our users."""
    logging.getLogger("matplotlib").setLevel(logging.ERROR)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        yield


class Odometry(gym.ObservationWrapper[dict[str, np.ndarray], np.ndarray, dict[str, np.ndarray]]):
    """Adds ``odometry``: the pose integrated from the commands since the reset."""

    def __init__(self, env: gym.Env[dict[str, np.ndarray], np.ndarray]) -> None:
        super().__init__(env)
        space = dict(env.observation_space.spaces)  # type: ignore[attr-defined]
        space["odometry"] = spaces.Box(-FAR, FAR, (3,), np.float64)
        self.observation_space = spaces.Dict(space)
        self._odometry = np.zeros(3)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._odometry = np.asarray(obs["pose"], dtype=float).copy()  # starts where it is put
        return self.observation(obs), info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        v, w = command_velocity(action)
        for _ in range(SUBSTEPS):
            x, y, th = self._odometry
            self._odometry = np.array(
                [
                    x + v * np.cos(th) * SIM_STEP,
                    y + v * np.sin(th) * SIM_STEP,
                    float(wrap_angle(th + w * SIM_STEP)),
                ]
            )
        return super().step(action)

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {**observation, "odometry": self._odometry.copy()}


class RoomExitOutcome(
    gym.Wrapper[dict[str, np.ndarray], np.ndarray, dict[str, np.ndarray], np.ndarray]
):
    """R_task, the end of an episode and ``is_success``: out of the room wins, a touch loses."""

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        obs, _, _, truncated, info = self.env.step(action)
        collided, outside = bool(obs["status"][0]), bool(obs["status"][1])
        reward = SUCCESS_REWARD if outside else COLLISION_REWARD if collided else STEP_REWARD
        info = {**info, "is_success": outside, "collision": collided and not outside}
        return obs, reward, outside or collided, truncated, info


def wrap(
    env: _RoomEnv, max_episode_steps: int = MAX_STEPS
) -> gym.Env[dict[str, np.ndarray], np.ndarray]:
    """A base with odometry, the task's outcome and a time limit."""
    return gym.wrappers.TimeLimit(RoomExitOutcome(Odometry(env)), max_episode_steps)


def make_irsim_env(
    rooms: str | Path | RoomSource = "plain",
    max_episode_steps: int = MAX_STEPS,
    laser_noise: bool = True,
    motion_noise: bool = True,
) -> gym.Env[dict[str, np.ndarray], np.ndarray]:
    """``teachrl/RoomExit-v0``: the ir-sim robot in rooms of ``rooms`` (a family or a file)."""
    return wrap(IrSimRoomEnv(rooms, laser_noise, motion_noise), max_episode_steps)


def make_practice_env(
    rooms: str | Path | RoomSource = "plain",
    max_episode_steps: int = MAX_STEPS,
    laser_noise: bool = True,
    motion_noise: bool = True,
) -> gym.Env[dict[str, np.ndarray], np.ndarray]:
    """The practice simulator in rooms of ``rooms``, noisy as the robot unless told not to be."""
    return wrap(PracticeRoomEnv(rooms, laser_noise, motion_noise), max_episode_steps)
