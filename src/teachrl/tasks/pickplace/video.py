"""Videos of pick-and-place episodes: MuJoCo's offscreen render of Fetch, or a drawing of any frame.

:func:`record_evaluation` is what ``teachrl evaluate --video out.mp4`` calls: it runs the usual
evaluation and records its first episodes. Fetch is rendered by MuJoCo offscreen (``MUJOCO_GL``
``egl`` or ``osmesa``, whichever works here, unless the user chose one); an environment that
cannot render pixels (our kinematic simulator) is drawn from its frames instead: a top view and a
side view of the table, the block, the goal and the gripper.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from teachrl.core.predicates import Frame
from teachrl.core.qtable import QTable
from teachrl.errors import UserError, require
from teachrl.session.evaluation import EvaluateConfig, Evaluation, evaluate
from teachrl.session.loop import TeachingSession
from teachrl.tasks.base import Task
from teachrl.tasks.pickplace import predicates as P

GL_BACKENDS = ("egl", "osmesa")
"""Headless OpenGL back ends MuJoCo can render with, in the order they are tried."""
FORMATS = (".mp4", ".gif")
"""Video formats :class:`VideoRecorder` writes (mp4 needs imageio-ffmpeg)."""
DEFAULT_FPS = 8
"""Frames (primitive steps) per second of video: slow enough to follow each r-action."""
PAUSE_FRAMES = 4
"""Copies of an episode's last frame, so the viewer sees how it ended."""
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


# -- recording -------------------------------------------------------------------------------
class VideoRecorder:
    """Collects RGB frames and writes them as an mp4 or gif.

    Use it as a context manager: frames added inside are written when the block ends.

    Args:
        path: where to write; the suffix (``.mp4`` or ``.gif``) chooses the format.
        fps: frames per second of the video.
    """

    def __init__(self, path: str | Path, fps: float = DEFAULT_FPS) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() not in FORMATS:
            raise UserError(
                f"cannot write a video to {self.path}: use a name ending in {' or '.join(FORMATS)}"
            )
        if fps <= 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        self.fps = fps
        self.frames: list[np.ndarray] = []

    def add(self, image: np.ndarray) -> None:
        """Append one RGB frame (height, width, 3) of ``uint8``."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"a video frame is (height, width, 3), got {image.shape}")
        self.frames.append(image.astype(np.uint8, copy=False))

    def pause(self, count: int = PAUSE_FRAMES) -> None:
        """Repeat the last frame ``count`` times (a still between episodes)."""
        if self.frames:
            self.frames.extend([self.frames[-1]] * count)

    def save(self) -> Path:
        """Write the frames to :attr:`path` and return it."""
        if not self.frames:
            raise UserError(f"no frames to write to {self.path}")
        imageio: Any = require("imageio.v2", "robotics")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.suffix.lower() == ".gif":
            imageio.mimsave(self.path, self.frames, duration=1000.0 / self.fps, loop=0)
            return self.path
        require("imageio_ffmpeg", "robotics")
        # Even dimensions: libx264's yuv420p needs them, and frames may come from any renderer.
        h, w = (d - d % 2 for d in self.frames[0].shape[:2])
        writer = imageio.get_writer(
            self.path, fps=self.fps, codec="libx264", quality=7, macro_block_size=1
        )
        try:
            for image in self.frames:
                writer.append_data(image[:h, :w])
        finally:
            writer.close()
        return self.path

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if kind is None:
            self.save()


def _render(session: TeachingSession) -> np.ndarray:
    """The picture of the session's current state: the environment's pixels, else a drawing."""
    image = session.env.render()
    if isinstance(image, np.ndarray) and image.ndim == 3:
        return image
    return draw_frame(session.frame)


def record_evaluation(
    table: QTable,
    task: Task,
    config: EvaluateConfig,
    path: str | Path,
    episodes: int = 3,
    fps: float = DEFAULT_FPS,
) -> Evaluation:
    """Evaluate ``table`` as :func:`~teachrl.session.evaluation.evaluate` does, recording a video.

    The whole evaluation runs (its scores are returned as usual); the first ``episodes`` of it
    are rendered, one video frame per primitive step, and written to ``path``.

    Args:
        table: the policy's Q-table.
        task: the task.
        config: the evaluation (environment, number of tasks, seed).
        path: the video file (``.mp4`` or ``.gif``).
        episodes: how many episodes to record.
        fps: frames per second of the video.

    Raises:
        UserError: for a bad file name, or when MuJoCo cannot render offscreen here.
    """
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    recorder = VideoRecorder(path, fps)
    options = dict(config.env_options)
    if config.env == "fetch":
        choose_gl_backend()
        options.setdefault("render_mode", "rgb_array")
        options.setdefault("default_camera_config", FETCH_CAMERA)
    config = dataclasses.replace(config, env_options=options)
    first = [-1]

    def on_step(session: TeachingSession) -> None:
        if first[0] < 0:
            first[0] = session.episode
        if session.episode - first[0] >= episodes:
            return
        try:
            recorder.add(_render(session))
        except UserError:
            raise
        except Exception as error:  # an OpenGL failure surfaces as many kinds of error
            backend = os.environ.get("MUJOCO_GL", "unset")
            raise UserError(
                f"offscreen rendering failed with MUJOCO_GL={backend} ({error}); try "
                f"MUJOCO_GL={'osmesa' if backend == 'egl' else 'egl'}"
            ) from error
        if session.done:
            recorder.pause()

    result = evaluate(table, task, config, on_step=on_step)
    recorder.save()
    return result
