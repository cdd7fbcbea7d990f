"""What a task's primitive command becomes for its environment, checked once per step.

A task's ``instantiate`` (and ``random_primitive``, ``blend``) returns a primitive command for
one step of the environment. For a ``Box`` action space it is an array of the space's shape
(pick-and-place's dx, dy, dz, grip); for a ``Discrete`` one (gymnasium's classic control, a
grid) it is the action's index, an int. The loop, teleoperation and the recorders all step the
environment through :class:`PrimitiveForm`, so a user's task that returns the wrong thing is
refused in one line naming the method, not deep in the environment's step.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from teachrl.errors import TaskLacks


class PrimitiveForm:
    """The form an environment's action space takes, for commands of the task ``task_name``."""

    def __init__(self, task_name: str, space: gym.Space[Any]) -> None:
        self.task_name = task_name
        self.shape: tuple[int, ...] | None = (
            space.shape if isinstance(space, gym.spaces.Box) else None
        )
        """The array a command must be, for a Box action space."""
        self.choices: tuple[int, int] | None = (
            (int(space.start), int(space.n)) if isinstance(space, gym.spaces.Discrete) else None
        )
        """(first index, how many), for a Discrete action space."""

    def to_env(self, command: Any, made_by: str, acting: object = None) -> Any:
        """``command`` as the environment takes it (float32 array, int, or as given for the
        other spaces), or a :class:`TaskLacks` naming ``made_by`` (the method that made it) and
        ``acting`` (the r-action, when one was). Every step passes here: the message is made
        only when a command is refused."""
        if self.shape is not None:
            if isinstance(command, np.ndarray) and command.shape == self.shape:
                return command.astype(np.float32)
            self._refuse(command, made_by, acting, f"an array of shape {self.shape}")
        if self.choices is not None:
            index = _index(command)
            first, n = self.choices
            if index is not None and first <= index < first + n:
                return index
            self._refuse(
                command,
                made_by,
                acting,
                f"one action index, an int from {first} to {first + n - 1}",
            )
        return command

    def recorded(self, command: Any) -> np.ndarray:
        """``command`` as a demonstration's trace keeps it: an array (an index as a 1-array)."""
        if self.choices is not None:
            return np.array([float(_index(command) or 0)])
        return np.asarray(command)

    def _refuse(self, command: Any, made_by: str, acting: object, wanted: str) -> None:
        what = f"{made_by} primitive for {acting}" if acting is not None else made_by
        raise TaskLacks(
            f"task {self.task_name}: {what} is {command!r}, where the environment takes {wanted}"
        )


def _index(command: Any) -> int | None:
    """An action index from an int, a numpy integer, or a one-element array holding one."""
    if isinstance(command, bool):
        return None
    if isinstance(command, int | np.integer):
        return int(command)
    if isinstance(command, np.ndarray) and command.size == 1:
        value = command.reshape(-1)[0]
        if isinstance(value, np.integer) or (
            isinstance(value, np.floating) and float(value).is_integer()
        ):
            return int(value)
    return None
