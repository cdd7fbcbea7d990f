"""The ``teachrl`` command.

Each sub-module registers its commands on :data:`app`; a command is a config, a plain function
(in the layer that owns the work) and a thin entry point here, so tests call the function
directly. Errors a user can cause become a one-line message and exit code 2.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from teachrl.errors import UserError

app = typer.Typer(
    name="teachrl",
    help="Teach a robot a task: demonstrate, learn with rQ-learning, correct it live.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

F = TypeVar("F", bound=Callable[..., Any])


def user_errors(fn: F) -> F:
    """Decorate a command so a :class:`UserError` prints one line and exits with code 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except UserError as exc:
            typer.secho(f"error: {exc}", err=True, fg="red")
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]


# Sub-command groups register themselves on import; the list is the CLI's table of contents.
_COMMAND_MODULES = (
    "learning",
    "demos",
    "policy",
    "teaching",
    "sessions",
    "hearing",
    "experiment",
    "console",
)


def _load_commands() -> None:
    import importlib

    for name in _COMMAND_MODULES:
        try:
            importlib.import_module(f"teachrl.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"teachrl.cli.{name}":
                raise


_load_commands()


def main() -> None:
    """Entry point: typer handles usage errors and exit codes; a stray :class:`UserError` (one
    raised outside a ``user_errors`` command) still becomes a one-line message and exit 2."""
    try:
        app()
    except UserError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        sys.exit(2)
