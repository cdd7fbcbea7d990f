"""The ``--task`` and ``--rooms`` options every task-aware command shares (and the two of the
learning loop that ``learn`` and ``experiment paper`` share).

``--task`` names a task in the registry (:data:`teachrl.tasks.TASKS`); each task has its own
default ``--env`` (pick-and-place: ``kinematic``; navigation: ``irsim``). ``--rooms`` is the
navigation task's: a room family (``plain``, ``furnished``, ``l-shaped``, ``many-doors``) or a
room file (ir-sim world YAML with ``exits``; see ``docs/navigation.md``).
"""

from __future__ import annotations

from typing import Annotated, Any

import typer

from teachrl.errors import UserError
from teachrl.tasks import PLUGIN_PROBLEMS, TASKS, Task, get_task

TaskOption = Annotated[
    str,
    typer.Option(
        "--task",
        help=f"The task: {', '.join(TASKS)}, or your own named in TEACHRL_TASKS=module:Factory.",
    ),
]
EnvOption = Annotated[
    str | None,
    typer.Option(
        help="Environment (default: the task's; pickplace: kinematic, navigation: irsim)."
    ),
]
RoomsOption = Annotated[
    str | None,
    typer.Option(
        help="navigation: rooms to use, a family (plain, furnished, l-shaped, many-doors) or a "
        "room file (.yaml)."
    ),
]

# How the robot learns with its teacher: learn and experiment paper share these two flags.
AskOption = Annotated[
    str, typer.Option(help="Unseen r-states the robot asks about: unruled or unseen (paper).")
]
CommandMarginOption = Annotated[
    float,
    typer.Option(help="A command's Q-value raised this much over the best other (paper: 0)."),
]


def task_options(task: str, rooms: str | None) -> dict[str, Any]:
    """The task's options from the flags (only a task with rooms takes ``--rooms``)."""
    return {} if rooms is None else {"rooms": rooms}


_told: set[str] = set()


def tell_plugin_problems() -> None:
    """Say once, on stderr, each user's task that could not be loaded (``TEACHRL_TASKS=
    module:Wrong``): the task found may come from the module itself, which registered it on
    import, and the entry's mistake was then never said."""
    for problem in PLUGIN_PROBLEMS:
        if problem not in _told:
            _told.add(problem)
            typer.secho(f"note: {problem}", err=True, fg="yellow")


def task_and_env(
    task: str, env: str | None, rooms: str | None, robot: bool = False
) -> tuple[Task, str]:
    """The task built from the flags (a bad ``--rooms`` fails here, in one line) and the
    environment's name, checked: the task's default, or with ``robot`` the one that stands for
    its real robot."""
    try:
        built = get_task(task, **task_options(task, rooms))
    except UserError as exc:
        if rooms is not None and "takes no option" in str(exc):
            raise UserError(f"--rooms is not an option of task {task}") from None
        raise
    tell_plugin_problems()
    name = env or (built.robot if robot else built.default_env)
    if name not in built.envs:
        raise UserError(
            f"task {built.name} has no environment {name!r}; choose from {', '.join(built.envs)}"
        )
    return built, name
