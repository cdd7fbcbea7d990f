"""``teachrl demos``: make, inspect and import demonstration sets.

- ``make``: the scripted non-expert demonstrates pick-and-place on the kinematic simulator;
- ``show``: one row per demonstration (frames, duration, strategy, success, r-steps after
  abstraction) and, with ``--rules``, the r-state -> r-action pairs Algorithm 1 draws from it;
- ``import``: motion-capture CSV files into a dataset.

:data:`demos_app` is public: other modules register more commands on it (``demos record``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from teachrl.cli import app, interrupted, user_errors
from teachrl.cli.output import table_console
from teachrl.cli.tasks import RoomsOption, TaskOption, task_and_env
from teachrl.cli.validate import check_output_dir
from teachrl.core.demonstrations import Trace, tried_episode
from teachrl.errors import NoDemonstrator, UserError
from teachrl.experiments.metrics import demonstrations_on_robot_clock
from teachrl.storage.datasets import (
    dataset_info,
    load_demonstrations,
    load_mocap_csv,
    save_demonstrations,
)
from teachrl.tasks import Task, get_task, make_env
from teachrl.tasks.base import scripted_demonstrations

demos_app = typer.Typer(help="Make, inspect and import demonstrations.", no_args_is_help=True)
app.add_typer(demos_app, name="demos")


def make_demonstrations(
    count: int,
    seed: int,
    out: Path,
    env_name: str | None = None,
    task_name: str = "pickplace",
    rooms: str | None = None,
) -> Path:
    """``count`` scripted demonstrations of ``task_name`` on ``env_name`` (the task's simulator
    when None), saved as a dataset in ``out``."""
    if count < 1:
        raise UserError(f"--count must be at least 1, not {count}")
    check_output_dir(out)
    if out.exists():
        raise UserError(f"{out} already exists; choose another directory or remove it")
    task, _ = task_and_env(task_name, env_name, rooms)
    env_name = env_name or task.simulator
    env = make_env(task, env_name)
    try:
        try:
            traces = scripted_demonstrations(task, env, count, np.random.default_rng(seed))
        except NoDemonstrator:  # the learners' way on (--demos-from, --demos 0) is not this one
            raise UserError(
                f"task {task.name} has no scripted demonstrator: define demonstrate(env, count, "
                f"rng) on it, or record demonstrations by keys (teachrl demos record --task "
                f"{task.name})"
            ) from None
    finally:
        env.close()
    meta = {"demonstrator": "scripted", "seed": seed, "count": count}
    return save_demonstrations(out, traces, task.name, env_name, meta=meta)


def import_mocap(csvs: list[Path], out: Path, task_name: str = "pickplace") -> Path:
    """Motion-capture CSV files (one demonstration each) of ``task_name`` saved as a dataset in
    ``out``."""
    check_output_dir(out)
    if out.exists():
        raise UserError(f"{out} already exists; choose another directory or remove it")
    traces = [load_mocap_csv(path, task_name) for path in csvs]
    meta = {"source": "mocap", "files": [p.name for p in csvs]}
    return save_demonstrations(out, traces, task_name, "mocap", meta=meta)


def dataset_task(path: Path) -> str | None:
    """The task a dataset directory demonstrates (None for a CSV file)."""
    return dataset_info(path).task if path.is_dir() else None


def demonstration_table(traces: list[Trace], task: Task, title: str) -> Table:
    """One row per demonstration: its size, motion, robot time, strategy, outcome, r-steps."""
    table = Table(title=title)
    for column, justify in (
        ("#", "right"),
        ("frames", "right"),
        ("duration", "right"),
        ("robot time", "right"),
        ("strategy", "left"),
        ("success", "left"),
        ("r-steps", "right"),
    ):
        table.add_column(column, justify=justify)  # type: ignore[arg-type]
    for n, trace in enumerate(traces):
        table.add_row(
            str(n),
            str(len(trace.frames)),
            f"{trace.duration:.2f} s",
            # On the one robot clock: a person's by keys is as long as they held the robot.
            f"{demonstrations_on_robot_clock([trace]):.2f} s",
            str(trace.meta.get("strategy", "-")),  # a scripted demonstrator's; a person's: none
            "yes" if trace.meta.get("success") else "no",
            str(len(tried_episode(trace, task))),
        )
    return table


@demos_app.command("make")
@user_errors
def make_command(
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset directory to create.")],
    count: Annotated[int, typer.Option(help="Number of demonstrations.")] = 5,
    seed: Annotated[int, typer.Option(help="Seed of the demonstrator.")] = 0,
    task: TaskOption = "pickplace",
    env: Annotated[
        str | None, typer.Option(help="Environment (default: the task's simulator).")
    ] = None,
    rooms: RoomsOption = None,
) -> None:
    """Record demonstrations by the scripted (noisy, non-expert) demonstrator."""
    try:
        path = make_demonstrations(count, seed, out, env, task, rooms)
    except KeyboardInterrupt:  # the dataset is written whole at the end, or not at all
        interrupted(f"nothing was saved to {out}: the demonstrations are written when all are made")
    typer.echo(f"{count} demonstrations saved to {path}")


@demos_app.command("show")
@user_errors
def show_command(
    path: Annotated[Path, typer.Argument(help="A dataset directory or a motion-capture CSV.")],
    rules: Annotated[
        bool, typer.Option("--rules", help="Also print each r-state -> r-action pair.")
    ] = False,
    task: Annotated[
        str | None,
        typer.Option("--task", help="The demonstrations' task (default: the dataset's)."),
    ] = None,
) -> None:
    """Describe the demonstrations in a dataset or CSV."""
    stored = dataset_task(path)
    if task is not None and stored is not None and task != stored:
        raise UserError(f"{path} holds {stored} demonstrations, not {task}: drop --task")
    task_obj = get_task(task or stored or "pickplace")
    traces = load_demonstrations(path, task_obj.name)
    table_console().print(demonstration_table(traces, task_obj, str(path)))
    if rules:
        for n, trace in enumerate(traces):
            typer.echo(f"\ndemonstration {n}:")
            for t in tried_episode(trace, task_obj):
                typer.echo(f"  {t.rstate} -> {t.raction}  (r={t.reward:+.1f}, {t.steps} steps)")


@demos_app.command("import")
@user_errors
def import_command(
    csv: Annotated[list[Path], typer.Argument(help="Motion-capture CSV file(s).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset directory to create.")],
    task: TaskOption = "pickplace",
) -> None:
    """Import motion-capture CSV files (one demonstration each) into a dataset."""
    path = import_mocap(csv, out, task)
    typer.echo(f"{len(csv)} demonstration(s) saved to {path}")
