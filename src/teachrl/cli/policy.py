"""``teachrl policy``: read a saved policy as the rules a person can check.

A relational policy is readable: every r-state's greedy r-action is one line
``If <r-state> Then <r-action>  (Q=...)``, best first (:meth:`teachrl.core.qtable.QTable.rules`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from teachrl.cli import app, user_errors
from teachrl.core.qtable import Rule
from teachrl.errors import UserError
from teachrl.storage.policies import load_policy_file, unfinished_run

policy_app = typer.Typer(help="Inspect saved policies.", no_args_is_help=True)
app.add_typer(policy_app, name="policy")


def policy_rules(path: Path, top: int | None = None) -> tuple[dict[str, object], list[Rule]]:
    """The meta and the best ``top`` rules (all when None) of the policy in ``path``."""
    if top is not None and top < 1:
        raise UserError(f"--top must be at least 1, not {top}")
    task, table, meta = load_policy_file(path)
    rules = table.rules()
    return {"task": task.name, **meta}, rules if top is None else rules[:top]


@policy_app.command("show")
@user_errors
def show_command(
    file: Annotated[Path, typer.Argument(help="The policy file (JSON).")],
    top: Annotated[int | None, typer.Option(help="Show only the best N rules.")] = None,
    task: Annotated[
        str | None, typer.Option("--task", help="The policy's task (checked against the file).")
    ] = None,
) -> None:
    """Print a policy as If-Then rules, best first."""
    meta, rules = policy_rules(file, top)
    if task is not None and task != meta["task"]:
        raise UserError(f"{file} is a {meta['task']} policy, not {task}: drop --task or fix it")
    described = ", ".join(
        f"{k} {meta[k]}" for k in ("task", "condition", "env", "episodes", "seed") if k in meta
    )
    if (run := unfinished_run(meta)) is not None:  # its episodes are what it was told to do
        described += f"; {run}: teachrl learn --resume goes on"
    typer.echo(f"# {file.name}: {described}")
    # Plain lines, not a rich table: a rule must stay on one line to be read (and grepped).
    for rule in rules:
        typer.echo(f"{rule}  [shown {rule.shown}, updated {rule.updates}]")
