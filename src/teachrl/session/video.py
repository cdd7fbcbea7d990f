"""Videos of evaluation episodes: ``teachrl evaluate --video out.mp4`` (or ``.gif``).

:func:`record_evaluation` runs the usual evaluation and records its first episodes, one video
frame per primitive step: the environment's own pixels where it renders them (the task's
``video_options`` ask for them: Fetch renders offscreen), else the task's drawing of each frame
(``Task.draw``: pick-and-place's table views, navigation's top view with the laser).
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from teachrl.core.predicates import TaskDefinitionError, task_code_failed
from teachrl.core.qtable import QTable
from teachrl.errors import UserError, require
from teachrl.session.evaluation import EvaluateConfig, Evaluation, evaluate
from teachrl.session.loop import TeachingSession
from teachrl.tasks.base import Task

FORMATS = (".mp4", ".gif")
"""Video formats :class:`VideoRecorder` writes (mp4 needs imageio-ffmpeg)."""
DEFAULT_FPS = 8
"""Frames (primitive steps) per second of video: slow enough to follow each r-action."""
PAUSE_FRAMES = 4
"""Copies of an episode's last frame, so the viewer sees how it ended."""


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
    """The picture of the session's current state: the environment's pixels, else the task's
    drawing of the frame. A failure is said in one line: offscreen OpenGL's, with the other
    backend to try, or the task's ``draw``'s, naming it (a task without MuJoCo is not told of
    MuJoCo)."""
    if session.env.render_mode is not None:
        try:
            image = session.env.render()
        except UserError:
            raise
        except Exception as error:  # an OpenGL failure surfaces as many kinds of error
            _quiet_half_made_gl()
            backend = os.environ.get("MUJOCO_GL", "unset")
            raise UserError(
                f"offscreen rendering failed with MUJOCO_GL={backend} ({error}); try "
                f"MUJOCO_GL={'osmesa' if backend == 'egl' else 'egl'}"
            ) from error
        if isinstance(image, np.ndarray) and image.ndim == 3:
            return image
    task = session.task
    try:
        image = np.asarray(task.draw(session.frame))
    except (UserError, TaskDefinitionError):
        raise
    except Exception as error:  # a user's drawing's own bug
        raise task_code_failed(f"task {task.name}'s draw", error) from error
    if image.ndim != 3 or image.shape[2] != 3:
        raise TaskDefinitionError(
            f"task {task.name}: draw(frame) returned an array of shape {image.shape}; return "
            "an RGB image, an array of shape (height, width, 3)"
        )
    return image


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
    options = {**task.video_options(config.env or task.default_env), **config.env_options}
    config = dataclasses.replace(config, env_options=options)
    first = [-1]

    def on_step(session: TeachingSession) -> None:
        if first[0] < 0:
            first[0] = session.episode
        if session.episode - first[0] >= episodes:
            return
        recorder.add(_render(session))
        if session.done:
            recorder.pause()

    result = evaluate(table, task, config, on_step=on_step)
    recorder.save()
    return result


def _quiet_half_made_gl() -> None:
    """After a failed offscreen context, keep its half-made objects' teardown quiet: their
    ``__del__`` raises AttributeErrors that Python prints below the one-line error. Installed
    once per process: a command that fails so ends; a long-lived one keeps one hook, not one
    per failure."""
    previous = sys.unraisablehook
    if getattr(previous, "quiets_half_made_gl", False):
        return

    def hook(unraisable: Any) -> None:
        module = getattr(unraisable.object, "__module__", None) or ""
        if isinstance(unraisable.exc_value, AttributeError) and module.startswith(
            ("mujoco", "gymnasium.envs.mujoco")
        ):
            return
        previous(unraisable)

    hook.quiets_half_made_gl = True  # type: ignore[attr-defined]
    sys.unraisablehook = hook
