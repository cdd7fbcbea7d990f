"""A fast kinematic simulator of a Cartesian gripper, a block and a goal.

It is the cheap simulator that teachrl interleaves with the robot (section 4 of the paper: "we
interleave a few seconds of simulation after each episode"), and it poses the same tasks as
FetchPickAndPlace: same world frame, same sampling of object and goal, same 4-number action
(dx, dy, dz scaled by 0.05 m, and the gripper: > 0 opens, <= 0 closes), same 25 Hz control period.

Physics is kinematic: the gripper moves exactly as commanded, clamped to the work volume (a move
that would leave it is refused and rewarded -10); a hand moved into the block at its height
pushes it (open fingers straddle it when it fits between them), and a block pushed off the table
has left the working area (-10, the episode ends); a closing gripper holds the block when it
is within the grasp tolerance; a held block moves with the gripper and may slip (``slip``); a
released block drops to the table.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.frame import (
    GRIPPER_HOME,
    OBSERVATION_SIZE,
    TABLE_HEIGHT,
    sample_task,
)

CONTROL_PERIOD = 0.04
"""Seconds of robot time per step (Fetch: 20 MuJoCo steps of 2 ms)."""
FINGERS_OPEN_WIDTH = 0.1
FINGERS_HOLDING_WIDTH = 0.05
BLOCK_HALF = 0.025
"""Half the block's side (m), as in Fetch."""
FINGER_HALF = 0.012
"""Half a finger's thickness (m)."""
FINGER_REACH = 0.020
"""How far (m) the fingertips reach below the gripper's position. Measured on Fetch: an open
gripper moved sideways along the fingers' axis pushes the block while it is up to 4.5 cm above
the block's centre (2 cm above its top), and passes over it from 4.6 cm
(``benchmarks/bench_transfer.py --contact``)."""
CONTACT_HEIGHT = BLOCK_HALF + FINGER_REACH
"""Height (m) of the hand above the block's centre below which its fingertips meet the block:
4.5 cm, inside ``dist(h, close)`` (2.5-5 cm)."""
TABLE_LOW = (1.05, 0.40)
TABLE_HIGH = (1.55, 1.10)
"""The table top's x-y extent (m, Fetch's world frame); a block pushed past it falls."""


class KinematicPickPlaceEnv(gym.Env[np.ndarray, np.ndarray]):
    """Pick a block and place it at a goal, kinematically; the paper's reward.

    Observation: gripper xyz, object xyz, goal xyz, finger opening (see ``frame.py``).
    Reward (``predicates.task_reward``): +100 when the object is within 5 cm of the goal
    (terminates), -10 when the object is dropped away from the goal or pushed off the table
    (terminates), -10 for a move refused at the work volume's edge, -1 otherwise. ``info`` has
    ``is_success``, ``out_of_bounds``, ``dropped``, ``off_table`` and ``robot_time`` (simulated
    robot seconds since reset).
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 25}
    control_period = CONTROL_PERIOD

    def __init__(
        self,
        max_episode_steps: int = 100,
        slip: float = 0.0,
        start_noise: float = 0.05,
        contacts: bool = True,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 240,
    ) -> None:
        if not 0 <= slip < 1:
            raise ValueError(f"slip must be in [0, 1), got {slip}")
        self.max_episode_steps = max_episode_steps
        self.slip = slip
        self.start_noise = start_noise
        self.contacts = contacts
        """The hand pushes the block instead of passing through it (see :meth:`_contact`)."""
        self.render_mode = render_mode
        self.height = height
        """With ``rgb_array``: the picture's height (a top view beside a side view, each square);
        ``width`` is accepted for the same call as Fetch's, the picture being twice as wide."""
        low = np.concatenate(
            [P.WORKSPACE_LOW - 0.5, P.WORKSPACE_LOW - 0.5, P.WORKSPACE_LOW - 0.5, [0.0]]
        )
        high = np.concatenate(
            [P.WORKSPACE_HIGH + 0.5, P.WORKSPACE_HIGH + 0.5, P.WORKSPACE_HIGH + 0.5, [0.1]]
        )
        self.observation_space = spaces.Box(low, high, shape=(OBSERVATION_SIZE,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self._lo = P.WORKSPACE_LOW.tolist()
        self._hi = P.WORKSPACE_HIGH.tolist()
        self._g = [0.0, 0.0, 0.0]
        self._o = [0.0, 0.0, 0.0]
        self._goal = [0.0, 0.0, 0.0]
        self._fingers = FINGERS_OPEN_WIDTH
        self._holding = False
        self._steps = 0

    # Plain Python floats on 3-vectors: far faster than numpy at this size (see benchmarks/).
    def _obs(self) -> np.ndarray:
        return np.array([*self._g, *self._o, *self._goal, self._fingers])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        start = GRIPPER_HOME + rng.uniform(-self.start_noise, self.start_noise, size=3)
        obj, goal = sample_task(rng, start)
        if options:
            obj = np.asarray(options.get("object", obj), dtype=float)
            goal = np.asarray(options.get("goal", goal), dtype=float)
            start = np.asarray(options.get("gripper", start), dtype=float)
        self._g = start.tolist()
        self._o = obj.tolist()
        self._goal = goal.tolist()
        self._fingers = FINGERS_OPEN_WIDTH
        self._holding = False
        self._steps = 0
        return self._obs(), {"is_success": False, "out_of_bounds": False, "robot_time": 0.0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a0, a1, a2, grip = (float(x) for x in action)
        g, o = self._g, self._o
        moved = [
            g[0] + max(-1.0, min(1.0, a0)) * P.ACTION_SCALE,
            g[1] + max(-1.0, min(1.0, a1)) * P.ACTION_SCALE,
            g[2] + max(-1.0, min(1.0, a2)) * P.ACTION_SCALE,
        ]
        lo, hi = self._lo, self._hi
        out = any(moved[i] < lo[i] or moved[i] > hi[i] for i in range(3))
        off_table = False
        if not out:
            if not self._holding and self.contacts:
                off_table = self._contact(g, moved)
            g = self._g = moved
        was_holding = self._holding
        if grip > 0:
            if self._holding:  # release: the block drops to the table
                self._holding = False
                o = self._o = [g[0], g[1], TABLE_HEIGHT]
            self._fingers = FINGERS_OPEN_WIDTH
        elif not self._holding:
            if self._fingers > P.FINGERS_OPEN and all(
                abs(g[i] - o[i]) < P.GRASP_TOLERANCE for i in range(3)
            ):
                self._holding = True
                self._fingers = FINGERS_HOLDING_WIDTH
            else:  # closes on nothing (an already closed gripper must open before it grasps)
                self._fingers = 0.0
        if self._holding:
            if self.slip and self.np_random.random() < self.slip:
                self._holding = False
                self._fingers = 0.0
                o = self._o = [g[0], g[1], TABLE_HEIGHT]
            else:
                o = self._o = list(g)
        self._steps += 1
        dx, dy, dz = o[0] - self._goal[0], o[1] - self._goal[1], o[2] - self._goal[2]
        success = dx * dx + dy * dy + dz * dz < P.SUCCESS_DISTANCE**2
        dropped = was_holding and not self._holding and not success
        reward = 100.0 if success else (-10.0 if out or dropped or off_table else -1.0)
        terminated = success or dropped or off_table
        truncated = not terminated and self._steps >= self.max_episode_steps
        info = {
            "is_success": success,
            "out_of_bounds": out,
            "dropped": dropped,
            "off_table": off_table,
            "robot_time": self._steps * CONTROL_PERIOD,
        }
        return self._obs(), reward, terminated, truncated, info

    def _contact(self, g: list[float], moved: list[float]) -> bool:
        """The hand meets the block: it pushes the block, or rests on it; True if it fell off.

        Fingers reach the block when their tips (:data:`FINGER_REACH` below the gripper) are
        below the block's top. Open fingers straddle
        the block when it fits between them (along y, the fingers' axis); otherwise the hand
        pushes the block along its horizontal motion, or, coming straight down, stops on top.
        Fetch does this with real contacts; without it a policy learned here may slide the hand
        into the block, which on Fetch knocks it away.
        """
        o = self._o
        # Until this matched Fetch, practice taught the robot that a sideways move 2.5-4.5 cm
        # above the block was safe, and on Fetch it pushed the block away.
        top = o[2] + CONTACT_HEIGHT
        if moved[2] >= top:
            return False
        dx, dy = moved[0] - o[0], moved[1] - o[1]
        outer = self._fingers / 2 + FINGER_HALF
        inner = self._fingers / 2 - FINGER_HALF
        if abs(dy) + BLOCK_HALF <= inner and abs(dx) < BLOCK_HALF:
            return False  # the block is between the fingers
        if abs(dx) >= BLOCK_HALF + FINGER_HALF or abs(dy) >= BLOCK_HALF + outer:
            return False  # no overlap
        mx, my = moved[0] - g[0], moved[1] - g[1]
        if abs(mx) < 1e-9 and abs(my) < 1e-9:
            moved[2] = top  # straight down onto the block: the hand rests on it
            return False
        if abs(mx) >= abs(my):
            o[0] = moved[0] + (BLOCK_HALF + FINGER_HALF) * (1.0 if mx > 0 else -1.0)
        else:
            o[1] = moved[1] + (BLOCK_HALF + outer) * (1.0 if my > 0 else -1.0)
        if not (TABLE_LOW[0] <= o[0] <= TABLE_HIGH[0] and TABLE_LOW[1] <= o[1] <= TABLE_HIGH[1]):
            o[2] = 0.0  # pushed off the table: it can never be delivered
            return True
        return False

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "rgb_array":
            # A drawing of the frame: this simulator has no pixels of its own.
            from teachrl.tasks.pickplace.frame import frame_from_observation
            from teachrl.tasks.pickplace.video import draw_frame

            return draw_frame(frame_from_observation(self._obs()), self.height)
        if self.render_mode != "ansi":
            return None
        g, o, goal = self._g, self._o, self._goal
        return (
            f"gripper ({g[0]:.3f}, {g[1]:.3f}, {g[2]:.3f}) fingers {self._fingers:.2f}  "
            f"object ({o[0]:.3f}, {o[1]:.3f}, {o[2]:.3f})  "
            f"goal ({goal[0]:.3f}, {goal[1]:.3f}, {goal[2]:.3f})"
        )
