"""Tasks: environments, predicates, rewards, experts and demonstrators, one package per task.

:data:`TASKS` is the one task registry: it maps a task's name to its factory. The shipped tasks
are registered here; a user's task registers with :func:`register_task` (see
``examples/corridor_task.py``) and is then found by :func:`get_task`, so ``learn()`` and every
command accept it by name. :func:`make_env` builds one of a task's environments by name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from teachrl.errors import UserError
from teachrl.tasks.base import Outcome, Task
from teachrl.tasks.navigation.task import NavigationTask
from teachrl.tasks.pickplace import PickPlaceTask

TASKS: dict[str, Callable[..., Task]] = {
    "pickplace": PickPlaceTask,
    "navigation": NavigationTask,
}

# Gymnasium ids, so `gymnasium.make("teachrl/PickPlaceKinematic-v0")` works too.
gym.register(
    id="teachrl/PickPlaceKinematic-v0",
    entry_point="teachrl.tasks.pickplace.kinematic:KinematicPickPlaceEnv",
)
gym.register(
    id="teachrl/PickPlaceFetch-v0",
    entry_point="teachrl.tasks.pickplace.fetch:make_fetch_env",
)
gym.register(id="teachrl/RoomExit-v0", entry_point="teachrl.tasks.navigation.envs:make_irsim_env")
gym.register(
    id="teachrl/RoomExitPractice-v0",
    entry_point="teachrl.tasks.navigation.envs:make_practice_env",
)


def register_task(name: str, factory: Callable[..., Task]) -> None:
    """Make a task known by ``name`` (its factory is called with the task's options)."""
    TASKS[name] = factory


def get_task(name: str, **options: Any) -> Task:
    """The task called ``name``, built with ``options`` (navigation: ``rooms``)."""
    try:
        factory = TASKS[name]
    except KeyError:
        raise UserError(f"unknown task {name!r}; choose from {', '.join(TASKS)}") from None
    try:
        return factory(**options)
    except TypeError:
        raise UserError(f"task {name} takes no option {', '.join(options)}") from None


def make_env(task: Task, env: str | None = None, **kwargs: Any) -> gym.Env[Any, Any]:
    """Build the environment ``env`` of ``task`` (its default environment when None)."""
    env = env or task.default_env
    try:
        factory = task.envs[env]
    except KeyError:
        raise UserError(
            f"task {task.name} has no environment {env!r}; choose from {', '.join(task.envs)}"
        ) from None
    return factory(**kwargs)


__all__ = ["TASKS", "Outcome", "Task", "get_task", "make_env", "register_task"]
