"""gymnasium-robotics' FetchPickAndPlace (a 7-DoF Fetch arm in MuJoCo) as the pick-and-place robot.

The adapter makes the physics-simulated arm present exactly the interface of our kinematic
simulator (:class:`~teachrl.tasks.pickplace.kinematic.KinematicPickPlaceEnv`), so predicates,
r-actions and learned policies move between the two unchanged. It is built only by wrapping
``gymnasium.make("FetchPickAndPlace-v4")``, one concern per wrapper (innermost first):

1. :class:`PrimitiveExecutor` (action and bounds): one 4-number primitive becomes as many Fetch
   control steps as the arm needs to carry it out. Fetch's mocap lags (a 5 cm command moves the
   gripper about 3 cm in one 40 ms control period) and its fingers take several periods to close,
   so the executor keeps a Cartesian set-point, drives the arm to it in closed loop and holds the
   gripper command until the fingers settle. A move whose set-point would leave the work volume
   is refused (no motion). Every control step counts in robot time.
2. :class:`PickPlaceObservation`: Fetch's dictionary observation becomes the 10-number frame of
   ``frame.py`` (gripper, block, goal, finger opening = the sum of the two finger joints).
3. :class:`PickPlaceReward`: the kinematic simulator's reward: +100 and terminate once the block
   is within 5 cm of the goal, -10 and terminate when it leaves the hand away from the goal, -10
   for a refused move, -1 otherwise (per primitive, however many control periods it took;
   ``robot_time`` counts those).
4. ``TimeLimit``: truncation after ``max_episode_steps`` primitives.

gymnasium-robotics is an optional extra (``teachrl[robotics]``); it is imported only here.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from teachrl.errors import UserError, require
from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.frame import GRIPPER_HOME, OBSERVATION_SIZE, frame_from_observation

FETCH_ID = "FetchPickAndPlace-v4"
"""The gymnasium-robotics environment the adapter wraps."""
ZOO_ID = "FetchPickAndPlace-v1"
"""The name the RL Zoo's hyper-parameter files give it."""
MUJOCO_BREAKING = (3, 12)
"""First MuJoCo release that gymnasium-robotics 1.4.2 does not work with (``set_joint_qpos``
compares an enum with a numpy integer; fixed upstream in Gymnasium-Robotics PR #330, unreleased)."""
MAX_CONTROL_STEPS = 6
"""Most Fetch control steps one primitive may take (a blocked move gives up after this many)."""
POSITION_TOLERANCE = 0.002
"""A move is done when the gripper is this close (m, per axis) to its set-point."""
FINGER_SETTLED = 0.002
"""The fingers have settled when their opening changes less than this (m) in a control step."""
TRACKING_GAIN = 1.5
"""Mocap command per metre of set-point error: Fetch covers about 2/3 of a command in one control
period, so commanding 1.5x the error lands near the set-point without overshooting it."""
BOUNDS_MARGIN = 0.003
"""Set-points are kept this far (m) inside the work volume, so the arm's small overshoot never
carries the gripper out of it; whether a move is refused is still decided on the exact volume."""
START_STEPS = 10
"""Most (uncounted) control steps used at reset to bring the arm to its random start."""
VIEWS_PER_CONTROL = 4
"""With an ``on_view`` observer: how many times it is called within one control step, between
equal slices of MuJoCo's sub-steps (a live view then has 4 x 25 states per robot second to show,
not 25: at the teaching speed 0.25 that is 25 per wall second rather than 6.25)."""


def check_mujoco_version(version: str | None = None) -> None:
    """Refuse a MuJoCo that gymnasium-robotics 1.4.2 cannot drive.

    Args:
        version: the version to check; the installed ``mujoco``'s by default.

    Raises:
        UserError: for MuJoCo >= 3.12, naming the pin that fixes it.

    >>> check_mujoco_version("3.11.0")
    """
    if version is None:
        try:
            mujoco = require("mujoco", "robotics")
        except RuntimeError as exc:  # MuJoCo checks MUJOCO_GL when it is imported
            raise UserError(f"{exc}: set it to egl or osmesa, or leave it unset") from None
        version = str(getattr(mujoco, "__version__", "0"))
    parts = []
    for piece in version.split(".")[:2]:
        digits = "".join(c for c in piece if c.isdigit())
        parts.append(int(digits) if digits else 0)
    if tuple(parts) >= MUJOCO_BREAKING:
        raise UserError(
            f"mujoco {version} is installed but gymnasium-robotics 1.4.2 needs mujoco<3.12 "
            "(Gymnasium-Robotics PR #330 is unreleased): pip install 'mujoco>=3.2,<3.12'"
        )


def _fingers(fetch_obs: dict[str, np.ndarray]) -> float:
    """Finger opening (m): the sum of the two finger joint positions."""
    o = fetch_obs["observation"]
    return float(o[9] + o[10])


FetchObs = dict[str, np.ndarray]
"""Fetch's goal-aware observation: ``observation``, ``achieved_goal``, ``desired_goal``."""


class RobotJoints:
    """gymnasium-robotics' MuJoCo helpers for one Fetch, its ``robot_get_obs`` read through
    joint addresses found once. The library looks each of the robot's 15 joints up by name,
    twice, at every control step, which took about a fifth of a Fetch episode's time; the
    positions and velocities are the same numbers. Every other helper is the library's own."""

    HINGE_OR_SLIDE = (2, 3)
    """``mjtJoint`` values of one-number joints, whose position is one entry of ``qpos``."""

    def __init__(self, utils: Any, names: list[str], qpos: np.ndarray, qvel: np.ndarray) -> None:
        self._utils = utils
        self._names = names
        self._qpos, self._qvel = qpos, qvel

    @classmethod
    def around(cls, base: Any) -> Any:
        """``base._utils`` with the quick ``robot_get_obs``; the library's own helpers where
        the model has a robot joint of more than one number (then nothing is gained)."""
        utils, model, names = base._utils, base.model, base._model_names.joint_names
        robot = [n for n in names if n.startswith("robot")]
        ids = [base._model_names.joint_name2id[n] for n in robot]
        if not ids or any(int(model.jnt_type[i]) not in cls.HINGE_OR_SLIDE for i in ids):
            return utils
        return cls(utils, names, model.jnt_qposadr[ids].copy(), model.jnt_dofadr[ids].copy())

    def robot_get_obs(self, model: Any, data: Any, joint_names: Any) -> tuple[Any, Any]:
        """The robot's joint positions and velocities, as ``mujoco_utils.robot_get_obs``."""
        if joint_names is not self._names:  # another model's names: the library's own way
            return self._utils.robot_get_obs(model, data, joint_names)  # type: ignore[no-any-return]
        return data.qpos[self._qpos], data.qvel[self._qvel]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._utils, name)


class PrimitiveExecutor(
    gym.Wrapper[FetchObs, np.ndarray, FetchObs, np.ndarray], gym.utils.RecordConstructorArgs
):
    """Carries out one pick-and-place primitive on Fetch over as many control steps as it takes.

    The primitive is the kinematic simulator's: (dx, dy, dz) in [-1, 1] scaled by
    ``ACTION_SCALE`` and a gripper command (> 0 opens, <= 0 closes). The executor adds the
    displacement to a set-point and tracks it until the gripper is within
    ``POSITION_TOLERANCE`` of it and the fingers have settled (or ``MAX_CONTROL_STEPS``
    passed, or the block reached the goal). Holding the set-point between primitives also keeps
    the arm from sagging. ``info`` gains ``out_of_bounds``, ``control_steps`` (this primitive) and
    ``robot_time`` (seconds since reset). At reset the arm moves, uncounted, to a random start
    within ``start_noise`` of home with its fingers open, as the kinematic simulator starts.
    """

    def __init__(self, env: gym.Env[dict[str, np.ndarray], np.ndarray], start_noise: float = 0.05):
        gym.utils.RecordConstructorArgs.__init__(self, start_noise=start_noise)
        super().__init__(env)
        if start_noise < 0:
            raise ValueError(f"start_noise must be >= 0, got {start_noise}")
        self.start_noise = start_noise
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        base = env.unwrapped
        self.control_period = float(base.dt)  # type: ignore[attr-defined]
        self._low = P.WORKSPACE_LOW + BOUNDS_MARGIN
        self._high = P.WORKSPACE_HIGH - BOUNDS_MARGIN
        self._target = GRIPPER_HOME.copy()
        self._obs: dict[str, np.ndarray] = {}
        self._control_steps = 0
        self._command = np.zeros(4, dtype=np.float32)
        self.on_control: Callable[[], None] | None = None
        """Called after every control step within a primitive (a live interface takes feedback
        between them, not only where each primitive ends)."""
        self.on_view: Callable[[], None] | None = None
        """Called ``VIEWS_PER_CONTROL`` times within every control step, between slices of its
        physics sub-steps (a live view shows the arm moving). The slices add up to exactly the
        sub-steps Fetch takes without an observer."""
        physics: Any = base
        physics._mujoco_step = self._mujoco_step  # this instance's physics, sliced for views
        physics._utils = RobotJoints.around(physics)

    @property
    def target(self) -> np.ndarray:
        """The gripper's current set-point (m, Fetch's world frame)."""
        return self._target.copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        base = self.env.unwrapped
        rng = base.np_random
        start = GRIPPER_HOME + rng.uniform(-self.start_noise, self.start_noise, size=3)
        if options:
            obs = self._place(options, obs)
            start = np.asarray(options.get("gripper", start), dtype=float)
        self._target = np.clip(start, self._low, self._high)
        self._obs = obs
        for _ in range(START_STEPS):
            obs, done = self._control(1.0)
            if done:
                break
        self._control_steps = 0
        info = {**info, "is_success": False, "out_of_bounds": False, "robot_time": 0.0}
        info["control_steps"] = 0
        return self._obs, info

    def _place(self, options: dict[str, Any], obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Put the block and the goal where ``options`` says (as the kinematic env allows)."""
        base: Any = self.env.unwrapped
        if "object" in options:
            qpos = base._utils.get_joint_qpos(base.model, base.data, "object0:joint").copy()
            qpos[:3] = np.asarray(options["object"], dtype=float)
            base._utils.set_joint_qpos(base.model, base.data, "object0:joint", qpos)
        if "goal" in options:
            base.goal = np.asarray(options["goal"], dtype=float).copy()
        base._mujoco.mj_forward(base.model, base.data)
        return dict(base._get_obs())

    def _mujoco_step(self, action: np.ndarray) -> None:
        """Fetch's physics for one control step (``MujocoRobotEnv._mujoco_step``): its
        ``n_substeps`` MuJoCo steps, in ``VIEWS_PER_CONTROL`` slices when a view watches."""
        base: Any = self.env.unwrapped
        total = int(base.n_substeps)
        if self.on_view is None:
            base._mujoco.mj_step(base.model, base.data, nstep=total)
            return
        done = 0
        for k in range(1, VIEWS_PER_CONTROL + 1):
            upto = round(total * k / VIEWS_PER_CONTROL)
            if upto > done:
                base._mujoco.mj_step(base.model, base.data, nstep=upto - done)
                done = upto
                self.on_view()

    def _control(self, grip: float) -> tuple[dict[str, np.ndarray], bool]:
        """One Fetch control step towards the set-point; True when the primitive is done."""
        before = self._obs
        error = self._target - before["observation"][0:3]
        self._command[:3] = np.clip(error * (TRACKING_GAIN / P.ACTION_SCALE), -1.0, 1.0)
        self._command[3] = grip
        obs, _, _, _, info = self.env.step(self._command)
        self._obs = obs
        self._control_steps += 1
        self._last_info = info
        if self.on_control is not None:
            self.on_control()
        if info.get("is_success"):
            return obs, True
        placed = np.all(np.abs(self._target - obs["observation"][0:3]) < POSITION_TOLERANCE)
        settled = abs(_fingers(obs) - _fingers(before)) < FINGER_SETTLED
        return obs, bool(placed and settled)

    def _grasps_block(self) -> bool:
        """True when a closing command now would close an open hand around the block."""
        o = self._obs["observation"]
        if o[9] + o[10] <= P.FINGERS_OPEN:
            return False
        return bool(np.all(np.abs(o[3:6] - o[0:3]) < P.GRASP_TOLERANCE))

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=float)
        moved = self._target + np.clip(action[:3], -1.0, 1.0) * P.ACTION_SCALE
        out = P.out_of_workspace(moved)
        if not out:
            self._target = np.clip(moved, self._low, self._high)
        grip = 1.0 if action[3] > 0 else -1.0
        start = self._control_steps
        if grip < 0 and not out and self._grasps_block():
            # The kinematic grasp centres the block in the hand (it snaps to the gripper); here the
            # open hand first centres itself on the block, so the held block sits where the
            # gripper is, as the predicates assume once they switch the target to the goal.
            self._target = np.clip(self._obs["observation"][3:6], self._low, self._high)
            for _ in range(MAX_CONTROL_STEPS):
                _, done = self._control(1.0)
                if done:
                    break
        for _ in range(MAX_CONTROL_STEPS):
            _, done = self._control(grip)
            if done:
                break
        info = dict(self._last_info)
        reward: SupportsFloat = 0.0
        # A block knocked off the table can never be delivered: end the episode there.
        truncated = bool(self._obs["observation"][5] < P.WORKSPACE_LOW[2] - 0.05)
        info["off_table"] = truncated
        info["is_success"] = bool(info.get("is_success", False))
        info["out_of_bounds"] = out
        info["control_steps"] = self._control_steps - start
        info["robot_time"] = self._control_steps * self.control_period
        return self._obs, reward, False, truncated, info


class PickPlaceObservation(
    gym.ObservationWrapper[np.ndarray, np.ndarray, FetchObs], gym.utils.RecordConstructorArgs
):
    """Fetch's dictionary observation as the 10-number pick-and-place frame (see ``frame.py``)."""

    def __init__(self, env: gym.Env[dict[str, np.ndarray], np.ndarray]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        low = np.concatenate([np.tile(P.WORKSPACE_LOW - 0.5, 3), [0.0]])
        high = np.concatenate([np.tile(P.WORKSPACE_HIGH + 0.5, 3), [0.1]])
        self.observation_space = spaces.Box(low, high, shape=(OBSERVATION_SIZE,), dtype=np.float64)
        self._buffer = np.zeros(OBSERVATION_SIZE)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        o = observation["observation"]
        out = np.empty(OBSERVATION_SIZE)
        out[0:6] = o[0:6]
        out[6:9] = observation["desired_goal"]
        # Joint positions may dip a hair below zero under contact; the frame's opening never does.
        out[9] = min(max(o[9] + o[10], 0.0), 0.1)
        return out


class PickPlaceReward(
    gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray], gym.utils.RecordConstructorArgs
):
    """The kinematic simulator's task reward (``predicates.task_reward``) on Fetch's frames.

    +100 when the block is within 5 cm of the goal (terminates); -10 when the block leaves the
    hand away from the goal (``info["dropped"]``, terminates); -10 for a refused move; -1
    otherwise. A primitive costs what it costs in the kinematic simulator however many control
    periods the arm needed, so Q-values mean the same on both (``robot_time`` has the rest).
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        self._frame: dict[str, Any] = {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._frame = frame_from_observation(obs)
        return obs, {**info, "dropped": False}

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, _, _, truncated, info = self.env.step(action)
        frame, self._frame = self._frame, frame_from_observation(obs)
        success = bool(info["is_success"])
        dropped = not success and P.dropped(frame, self._frame)
        # A block knocked off the table has left the working area for good: the paper's -10,
        # and the end. (Ended without a penalty, pushing it off looked like a cheap way out.)
        off = not success and bool(info.get("off_table", False))
        if success:
            reward = 100.0
        elif dropped or off or info["out_of_bounds"]:
            reward = -10.0
        else:
            reward = -1.0
        info["dropped"] = dropped
        terminated = success or dropped or off
        return obs, reward, terminated, truncated and not terminated, info


class FetchPickAndPlace(
    gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray], gym.utils.RecordConstructorArgs
):
    """The outermost layer: names the adapter and exposes ``control_period`` and the limit."""

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], max_episode_steps: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, max_episode_steps=max_episode_steps)
        super().__init__(env)
        self.max_episode_steps = max_episode_steps
        self.control_period = float(env.unwrapped.dt)  # type: ignore[attr-defined]
        self.max_control_periods = max_episode_steps * MAX_CONTROL_STEPS
        """The longest an episode lasts in control periods (what a test of the standard
        environment's policies is given, to be tested as long as the adapter's)."""


def make_goal_env(**kwargs: Any) -> gym.Env[Any, Any]:
    """FetchPickAndPlace-v4 itself, without the adapter: what off-the-shelf RL trains on.

    Goal-conditioned dictionary observations, Fetch's own 4-number actions (one per 40 ms control
    period) and its 50-step limit. A reset with seed ``s`` places the block and the goal where
    the adapter's reset with ``s`` does (the adapter also moves the gripper to a random start).
    """
    check_mujoco_version()
    with contextlib.redirect_stderr(io.StringIO()):
        robotics: Any = require("gymnasium_robotics", "robotics")
    gym.register_envs(robotics)
    return gym.make(FETCH_ID, **kwargs)


def make_fetch_env(
    max_episode_steps: int = 100,
    start_noise: float = 0.05,
    render_mode: str | None = None,
    **kwargs: Any,
) -> gym.Env[np.ndarray, np.ndarray]:
    """FetchPickAndPlace-v4 behind the pick-and-place adapter (the robot).

    Args:
        max_episode_steps: primitives per episode before truncation.
        start_noise: the arm starts within this distance (m, per axis) of home.
        render_mode: ``rgb_array`` for videos (needs ``MUJOCO_GL=egl`` or ``osmesa``).
        **kwargs: passed to ``gymnasium.make`` (e.g. ``width``, ``height``).

    Raises:
        MissingExtraError: when gymnasium-robotics is not installed.
        UserError: when the installed MuJoCo is too new for gymnasium-robotics.
    """
    if render_mode == "rgb_array":
        from teachrl.tasks.pickplace.video import FETCH_CAMERA, choose_gl_backend

        choose_gl_backend()  # sets MUJOCO_GL only where the user has not
        kwargs.setdefault("default_camera_config", FETCH_CAMERA)
    check_mujoco_version()
    # gymnasium-robotics prints a notice about its Adroit hand environments to stderr on
    # import; it has nothing to do with Fetch and would clutter every command's output.
    with contextlib.redirect_stderr(io.StringIO()):
        robotics: Any = require("gymnasium_robotics", "robotics")
    gym.register_envs(robotics)
    # Fetch's own limit counts control steps; ours counts primitives, so leave Fetch room for all.
    fetch = gym.make(
        FETCH_ID,
        max_episode_steps=max_episode_steps * MAX_CONTROL_STEPS + START_STEPS,
        render_mode=render_mode,
        **kwargs,
    )
    env: gym.Env[Any, Any] = PrimitiveExecutor(fetch, start_noise=start_noise)
    env = PickPlaceObservation(env)
    env = PickPlaceReward(env)
    env = gym.wrappers.TimeLimit(env, max_episode_steps=max_episode_steps)
    return FetchPickAndPlace(env, max_episode_steps)
