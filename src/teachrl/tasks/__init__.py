"""Tasks: environments, predicates, rewards, experts and demonstrators, one package per task.

:data:`TASKS` is the one task registry: it maps a task's name to its factory. The shipped tasks
are registered here. A user's task joins it in one of three ways, and is then found by
:func:`get_task`, so ``learn()`` and every command accept it by name:

- in Python, :func:`register_task` (``examples/corridor_task.py``), for that process;
- for the ``teachrl`` command, the environment variable ``TEACHRL_TASKS``: ``module:Factory``
  entries separated by commas or spaces (the factory's ``name`` names the task;
  ``name=module:Factory`` names it otherwise), importable from ``PYTHONPATH`` or the current
  directory. Every process reads it, so worker processes and the policy files of the task find
  it too;
- for an installed package, an entry point in the group ``teachrl.tasks``
  (``[project.entry-points."teachrl.tasks"] wallreach = "mytask:WallReachTask"``).

:func:`make_env` builds one of a task's environments by name.
"""

from __future__ import annotations

import copy
import importlib
import inspect
import os
import re
import sys
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

import gymnasium as gym

from teachrl.core.relational import RAction
from teachrl.errors import UserError
from teachrl.tasks.base import Outcome, Task
from teachrl.tasks.navigation.task import NavigationTask
from teachrl.tasks.pickplace import PickPlaceTask

TASKS: dict[str, Callable[..., Task]] = {
    "pickplace": PickPlaceTask,
    "navigation": NavigationTask,
}

# Gymnasium ids, so `gymnasium.make("teachrl/PickPlaceKinematic-v0")` works too.
GYM_IDS: dict[tuple[str, str], str] = {
    ("pickplace", "kinematic"): "teachrl/PickPlaceKinematic-v0",
    ("pickplace", "fetch"): "teachrl/PickPlaceFetch-v0",
    ("navigation", "irsim"): "teachrl/RoomExit-v0",
    ("navigation", "practice"): "teachrl/RoomExitPractice-v0",
}
"""The gymnasium id of each shipped task's environment (a dataset names it, so Minari's
``recover_environment`` can make it again)."""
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


ENV_VAR = "TEACHRL_TASKS"
"""The environment variable that names users' tasks (``module:Factory,other:Task``)."""
ENTRY_POINTS = "teachrl.tasks"
"""The entry-point group of installed packages' tasks."""
PLUGIN_PROBLEMS: list[str] = []
"""Why a task named in :data:`ENV_VAR` or by an entry point could not be loaded (said when a
task is not found, rather than failing every command, ``--help`` included)."""


def _import(spec: str) -> Callable[..., Task]:
    """The factory ``module:attribute`` names; the current directory is searched as well."""
    module_name, _, attribute = spec.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"{spec!r} is not module:Factory")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError:
        if os.getcwd() in sys.path:
            raise
        sys.path.append(os.getcwd())  # a console script's path lacks it
        module = importlib.import_module(module_name)
    factory: Callable[..., Task] = getattr(module, attribute)
    if not callable(factory):
        raise ValueError(f"{spec} is a {type(factory).__name__}, not a task class or factory")
    return factory


def _own_name(factory: Callable[..., Task]) -> str | None:
    """The name a factory's tasks have: a task class's own, or (a function) that of a task it
    makes with no options; None when it cannot make one so."""
    name = getattr(factory, "name", None)
    if isinstance(name, str) and name:
        return name
    try:
        name = getattr(factory(), "name", None)
    except (Exception, SystemExit):  # it needs options, or fails (sys.exit too): the caller
        return None  # keys it by its module:name
    return name if isinstance(name, str) and name else None


def _lazy(load: Callable[[], Callable[..., Task]]) -> Callable[..., Task]:
    """A factory that imports the real one when a task is first built."""

    def factory(**options: Any) -> Task:
        return load()(**options)

    return factory


_plugins_loaded = False


def load_plugins() -> None:
    """Add the users' tasks (:data:`ENV_VAR`, :data:`ENTRY_POINTS`) to :data:`TASKS`, once.

    Called on the first lookup, not when this package is imported: a user's task module
    imports teachrl's modules, and loading it from the middle of teachrl's own imports would
    find them half made.
    """
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    # Commas or spaces between entries: no module path or factory name holds either.
    for spec in filter(None, re.split(r"[,\s]+", os.environ.get(ENV_VAR, ""))):
        name, _, target = spec.rpartition("=")  # ("", "", spec) when no name is given
        try:
            factory = _import(target)
            TASKS[name or _own_name(factory) or target] = factory
        except (Exception, SystemExit) as exc:  # any import error of a user's module; one
            # that calls sys.exit() on import would end the command with its code, unsaid
            why = f"it called sys.exit({exc.code!r})" if isinstance(exc, SystemExit) else exc
            PLUGIN_PROBLEMS.append(f"{ENV_VAR}: cannot load {target} ({why})")
    try:
        found = list(entry_points(group=ENTRY_POINTS))
    except Exception as exc:  # broken package metadata
        PLUGIN_PROBLEMS.append(f"entry points {ENTRY_POINTS}: {exc}")
        found = []
    for point in found:
        TASKS.setdefault(point.name, _lazy(point.load))


def where_tasks_come_from() -> str:
    """The tasks there are, how to add one, and why a named one could not be loaded."""
    why = f" ({'; '.join(PLUGIN_PROBLEMS)})" if PLUGIN_PROBLEMS else ""
    return f"choose from {', '.join(TASKS)}, or name your own in {ENV_VAR}=module:Factory{why}"


def get_task(name: str, **options: Any) -> Task:
    """The task called ``name``, built with ``options`` (navigation: ``rooms``)."""
    if name not in TASKS:
        load_plugins()
    try:
        factory = TASKS[name]
    except KeyError:
        raise UserError(f"unknown task {name!r}; {where_tasks_come_from()}") from None
    try:
        inspect.signature(factory).bind(**options)
    except TypeError as exc:
        if options:
            raise UserError(f"task {name} takes no option {', '.join(options)}") from None
        raise UserError(  # a factory that wants arguments is no task factory (json:loads)
            f"task {name}: {getattr(factory, '__name__', factory)} cannot be called with no "
            f"arguments ({exc}); name a class or function that makes the task"
        ) from None
    except ValueError:  # no signature to read (a builtin): the call says
        pass
    try:
        task = factory(**options)
    except UserError:
        raise
    except (ImportError, AttributeError) as exc:  # an entry point's module or its factory
        raise UserError(f"task {name}: cannot load it ({exc})") from None
    except (Exception, SystemExit) as exc:  # a user's factory that fails (or exits): one line
        raise UserError(
            f"task {name}: making it failed ({type(exc).__name__}: {exc}); fix its factory"
        ) from None
    if not any(hasattr(task, a) for a in ("name", "actions", "envs")):  # None, a str: no task
        made = "None" if task is None else f"a {type(task).__name__} ({task!r:.40})"
        raise UserError(
            f"task {name}: its factory {getattr(factory, '__name__', factory)} returned "
            f"{made}, not a task; make it return the task"
        )
    if getattr(task, "name", None) != name:
        # Registered under another name (name=module:Factory, an entry point's own name): the
        # task takes it, so the files it writes name what finds it again. A copy: a factory
        # may hand out one object under several names.
        try:
            task = copy.copy(task)
            task.name = name
        except (AttributeError, TypeError):
            raise UserError(
                f"task {name}: its factory makes task {getattr(task, 'name', None)!r}, "
                "whose name cannot be changed; register it under that name"
            ) from None
    _check_actions(task)
    return task


def _check_actions(task: Task) -> None:
    """Refuse, in one line, a task whose ``actions`` are no r-actions (strings, atoms, none),
    which would otherwise fail deep in the first episode."""
    actions = getattr(task, "actions", None)
    if not isinstance(actions, tuple | list) or not actions:
        raise UserError(
            f"task {task.name}: give it actions, a tuple of its r-actions, e.g. "
            '(RAction.parse("move(left)"), RAction.parse("move(right)"))'
        )
    for action in actions:
        if not isinstance(action, RAction):
            hint = f"RAction.parse({action!r})" if isinstance(action, str) else "RAction.parse(...)"
            raise UserError(
                f"task {task.name}: its actions hold {action!r}, a {type(action).__name__}; "
                f"give r-actions, e.g. {hint}"
            )


def plain_options(name: str, options: Any) -> Any:
    """Task ``name``'s ``options`` without those given at its factory's own default
    (navigation's ``rooms="plain"`` is the run without ``--rooms``): what a resumed run's
    options are compared as. Anything but a mapping is given back as it is."""
    if not isinstance(options, dict):
        return options
    try:
        params = inspect.signature(TASKS[name]).parameters
    except (KeyError, TypeError, ValueError):  # unknown, or no signature to read
        return dict(options)
    return {
        key: value
        for key, value in options.items()
        if key not in params
        or params[key].default is inspect.Parameter.empty
        or params[key].default != value
    }


def option_files(options: Any) -> dict[str, str]:
    """What each task option that names a file holds (a digest of its bytes), by option:
    navigation's ``rooms`` file. A resumed run records and compares it, so that a room file
    edited between two invocations is not taken for the same task."""
    import hashlib
    from pathlib import Path

    digests = {}
    for key, value in options.items() if isinstance(options, dict) else ():
        # A path (a suffix or a directory in it): a bare word is a name, as navigation's
        # family "plain" is even where a file of that name lies in the working directory.
        path = Path(value) if isinstance(value, str | Path) and str(value) else None
        if path is not None and (path.suffix or len(path.parts) > 1) and path.is_file():
            digests[key] = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    return digests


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


def make_limited_env(task: Task, env: str | None, steps: int | None) -> gym.Env[Any, Any]:
    """:func:`make_env`, its episodes cut at ``steps`` primitive steps when given: by the
    factory's own ``max_episode_steps`` when it takes one (the shipped tasks'), else by
    gymnasium's ``TimeLimit`` (a user's environment need not know the option: the call that
    refuses it is answered with the wrapper)."""
    if steps is None:
        return make_env(task, env)
    try:
        return make_env(task, env, max_episode_steps=steps)
    except TypeError as exc:  # a factory, or the env it passes options on to, without it
        if "max_episode_steps" not in str(exc):
            raise
    return gym.wrappers.TimeLimit(make_env(task, env), max_episode_steps=steps)


__all__ = [
    "TASKS",
    "Outcome",
    "Task",
    "get_task",
    "load_plugins",
    "make_env",
    "make_limited_env",
    "option_files",
    "plain_options",
    "register_task",
    "where_tasks_come_from",
]
