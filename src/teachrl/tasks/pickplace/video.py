"""Pictures of pick-and-place episodes: MuJoCo's offscreen render of Fetch, or a drawing of a frame.

Fetch is rendered by MuJoCo offscreen (``MUJOCO_GL`` ``egl`` or ``osmesa``, whichever works here,
unless the user chose one; :func:`choose_gl_backend`); an environment that cannot render pixels
(our kinematic simulator) is drawn from its frames instead (:func:`draw_frame`): a top view and a
side view of the table, the block, the goal and the gripper. Recording the video is
:mod:`teachrl.session.video`'s.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from teachrl.core.predicates import Frame
from teachrl.errors import UserError
from teachrl.tasks.pickplace import predicates as P

GL_BACKENDS = ("egl", "osmesa")
"""Headless OpenGL back ends MuJoCo can render with, in the order they are tried."""
FETCH_CAMERA = {
    "distance": 1.3,
    "azimuth": 150.0,
    "elevation": -28.0,
    "lookat": np.array([1.3, 0.75, 0.45]),
}
"""A closer view of the table than Fetch's default camera (which shows the whole robot)."""

_PROBE = "import mujoco; c = mujoco.GLContext(64, 64); c.make_current(); c.free()"


def _probe(backend: str) -> bool:
    """Whether MuJoCo can open an offscreen context with ``backend`` (in a fresh process, because
    PyOpenGL fixes its platform at first import)."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        result = subprocess.run(
            [sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=60, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return result.returncode == 0


def choose_gl_backend() -> str:
    """The OpenGL back end for MuJoCo's offscreen rendering, set in ``MUJOCO_GL`` if unset.

    A ``MUJOCO_GL`` the user set is kept as it is; otherwise ``egl`` then ``osmesa`` are tried.

    Raises:
        UserError: when neither works.
    """
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    for backend in GL_BACKENDS:
        if _probe(backend):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
    raise UserError(
        "MuJoCo cannot render offscreen here: install libegl1 (MUJOCO_GL=egl) or libosmesa6 "
        "(MUJOCO_GL=osmesa), e.g. apt-get install libegl1 libosmesa6"
    )


# -- Fetch's live view (the web console) -----------------------------------------------------
@dataclass(frozen=True)
class FetchState:
    """What a picture of Fetch needs: the joints, the mocap target and the goal (copies)."""

    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    goal: np.ndarray


class FetchView:
    """Fetch's live view: MuJoCo's offscreen render of captured states, in the caller's thread.

    :meth:`capture` copies the simulation's state (a few hundred numbers); :meth:`render` poses
    a model and data of the view's own and renders them as ``evaluate --video`` does
    (gymnasium's renderer, :data:`FETCH_CAMERA`), so rendering can run in a thread of its own
    while the physics goes on. The OpenGL context is made by the first :meth:`render`, in the
    thread that renders, and freed by :meth:`close` there. Within a primitive the view is told
    of every slice of sub-steps (``PrimitiveExecutor.on_view``).

    Args:
        env: the Fetch environment (``make_fetch_env``).
        height: picture height in pixels; the width is 4/3 of it.
    """

    def __init__(self, env: Any, height: int) -> None:
        import mujoco

        choose_gl_backend()
        self._mujoco = mujoco
        self._env = env
        self._base: Any = env.unwrapped
        self.height = int(height)
        self.width = int(height) * 4 // 3
        self._model = _copy_model(self._base.model)
        self._model.vis.global_.offwidth = max(self._model.vis.global_.offwidth, self.width)
        self._model.vis.global_.offheight = max(self._model.vis.global_.offheight, self.height)
        self._data = mujoco.MjData(self._model)
        self._target = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_SITE, "target0")
        self._renderer: Any = None

    def capture(self, frame: Any = None) -> FetchState:
        """The simulation's state now (``frame`` is not needed: the physics has more)."""
        data = self._base.data
        return FetchState(
            data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy(), self._base.goal.copy()
        )

    def render(self, state: FetchState) -> np.ndarray:
        mujoco, model, data = self._mujoco, self._model, self._data
        if self._renderer is None:
            # Gymnasium's renderer, as Fetch's own render uses: it picks the OpenGL back end from
            # MUJOCO_GL when it is made (mujoco.Renderer fixes it when mujoco is imported).
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(
                model, data, FETCH_CAMERA, width=self.width, height=self.height
            )
        data.qpos[:] = state.qpos
        data.mocap_pos[:] = state.mocap_pos
        data.mocap_quat[:] = state.mocap_quat
        mujoco.mj_forward(model, data)
        # The goal marker, placed as Fetch's own render callback places it.
        offset = data.site_xpos[0] - model.site_pos[0]
        model.site_pos[self._target] = state.goal - offset
        mujoco.mj_kinematics(model, data)
        image: np.ndarray = self._renderer.render("rgb_array")
        return image

    def on_motion(self, callback: Callable[[Any], None] | None) -> None:
        """Have ``callback(capture)`` called within every control step (between sub-steps)."""
        self._env.set_wrapper_attr(
            "on_view", None if callback is None else (lambda: callback(self.capture()))
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _copy_model(model: Any) -> Any:
    import copy

    return copy.deepcopy(model)


# -- drawing a frame (for environments that render no pixels) -------------------------------
_SIZE = 240
_BACKGROUND = np.array([250, 250, 250], dtype=np.uint8)
_TABLE = np.array([205, 185, 150], dtype=np.uint8)
_BLOCK = np.array([200, 30, 30], dtype=np.uint8)
_GOAL = np.array([40, 170, 60], dtype=np.uint8)
_OPEN = np.array([40, 90, 220], dtype=np.uint8)
_CLOSED = np.array([20, 20, 60], dtype=np.uint8)


def _square(
    image: np.ndarray, centre: tuple[float, float], half: int, colour: np.ndarray, hollow: bool
) -> None:
    """Paint a square of half-side ``half`` pixels at ``centre`` (column, row), clipped."""
    h, w = image.shape[:2]
    c, r = round(centre[0]), round(centre[1])
    r0, r1, c0, c1 = max(r - half, 0), min(r + half + 1, h), max(c - half, 0), min(c + half + 1, w)
    if r0 >= r1 or c0 >= c1:
        return
    if not hollow:
        image[r0:r1, c0:c1] = colour
        return
    image[r0:r1, c0 : c0 + 2] = colour
    image[r0:r1, c1 - 2 : c1] = colour
    image[r0 : r0 + 2, c0:c1] = colour
    image[r1 - 2 : r1, c0:c1] = colour


def draw_frame(frame: Frame, size: int = _SIZE) -> np.ndarray:
    """A picture of a pick-and-place frame: top view (x right, y up) beside a side view (x, z).

    Args:
        frame: the frame (gripper, object, goal, fingers).
        size: height of the picture in pixels (it is twice as wide).

    Returns:
        An RGB ``uint8`` array of shape (size, 2 * size, 3).
    """
    low, high = P.WORKSPACE_LOW, P.WORKSPACE_HIGH
    image = np.empty((size, 2 * size, 3), dtype=np.uint8)
    image[:] = _BACKGROUND
    span = float(np.max(high - low))
    scale = (size - 20) / span

    def to_pixel(a: float, b: float, axes: tuple[int, int], offset: int) -> tuple[float, float]:
        return (
            offset + 10 + (a - low[axes[0]]) * scale,
            size - 10 - (b - low[axes[1]]) * scale,
        )

    for offset, axes in ((0, (0, 1)), (size, (0, 2))):
        c0, r0 = to_pixel(low[axes[0]], high[axes[1]], axes, offset)
        c1, r1 = to_pixel(high[axes[0]], low[axes[1]], axes, offset)
        image[int(r0) : int(r1), int(c0) : int(c1)] = _TABLE
        points = (
            (frame["goal"], _GOAL, 0.025, False),
            (frame["object"], _BLOCK, 0.025, False),
            (frame["gripper"], _OPEN if P.gripper_open(frame) else _CLOSED, 0.02, True),
        )
        for position, colour, radius, hollow in points:
            p = np.asarray(position, dtype=float)
            centre = to_pixel(float(p[axes[0]]), float(p[axes[1]]), axes, offset)
            _square(image, centre, max(int(radius * scale), 2), colour, hollow)
    image[:, size - 1 : size + 1] = 0  # the border between the two views
    return image
