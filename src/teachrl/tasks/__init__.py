"""Tasks: environments, predicates, rewards and experts, one package per task.

:data:`TASKS` maps a task's name to its factory; :func:`make_env` builds one of a task's
environments by name (``kinematic`` is our simulator, ``fetch`` the MuJoCo robot).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from teachrl.errors import UserError
from teachrl.tasks.base import Outcome, Task
from teachrl.tasks.pickplace import PickPlaceTask

TASKS: dict[str, Callable[[], Task]] = {"pickplace": PickPlaceTask}

# Gymnasium ids, so `gymnasium.make("teachrl/PickPlaceKinematic-v0")` works too.
gym.register(
    id="teachrl/PickPlaceKinematic-v0",
    entry_point="teachrl.tasks.pickplace.kinematic:KinematicPickPlaceEnv",
)
gym.register(
    id="teachrl/PickPlaceFetch-v0",
    entry_point="teachrl.tasks.pickplace.fetch:make_fetch_env",
)


def get_task(name: str) -> Task:
    """The task called ``name``."""
    try:
        return TASKS[name]()
    except KeyError:
        raise UserError(f"unknown task {name!r}; choose from {', '.join(TASKS)}") from None


def make_env(task: Task, env: str, **kwargs: Any) -> gym.Env[Any, Any]:
    """Build the environment ``env`` of ``task``."""
    try:
        factory = task.envs[env]
    except KeyError:
        raise UserError(
            f"task {task.name} has no environment {env!r}; choose from {', '.join(task.envs)}"
        ) from None
    return factory(**kwargs)


__all__ = ["TASKS", "Outcome", "Task", "get_task", "make_env"]
