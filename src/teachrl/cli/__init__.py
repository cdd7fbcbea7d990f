"""The ``teachrl`` command.

Each sub-module registers its commands on :data:`app`; a command is a config, a plain function
(in the layer that owns the work) and a thin entry point here, so tests call the function
directly. Errors a user can cause become a one-line message and exit code 2.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, TypeVar

import typer

from teachrl.core.predicates import TaskDefinitionError
from teachrl.errors import UserError
from teachrl.stopping import STOPS

app = typer.Typer(
    name="teachrl",
    help="Teach a robot a task: demonstrate, learn with rQ-learning, correct it live.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        from teachrl import __version__

        typer.echo(f"teachrl {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main_options(
    _version_flag: bool = typer.Option(
        False,
        "--version",
        help="Print teachrl's version and exit.",
        callback=_version,
        is_eager=True,
    ),
) -> None:
    """Teach a robot a task: demonstrate, learn with rQ-learning, correct it live."""


def _flags_take_no_value() -> None:
    """Show flags as flags in the help: typer 0.29 gives every one a ``<bool>`` type column
    (``--json <bool>``), which reads as if it took a value; ``--json yes`` is refused."""
    from typer.core import TyperOption

    shown = getattr(TyperOption, "display_type_rich", None)
    if shown is None:  # another typer: nothing to mend
        return

    def display_type_rich(self: Any, ctx: Any) -> str | None:
        return None if getattr(self, "is_flag", False) else shown(self, ctx)

    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_flags_take_no_value()

F = TypeVar("F", bound=Callable[..., Any])


def interrupted(kept: str) -> NoReturn:
    """End a command stopped by Ctrl-C or SIGTERM: one line saying what ``kept`` (what was
    saved, and how to go on), and exit code 130."""
    typer.secho(f"interrupted: {kept}", err=True, fg="yellow")
    raise typer.Exit(130)


def user_errors(fn: F) -> F:
    """Decorate a command so a :class:`UserError` prints one line and exits with code 2; its
    options are checked first by the one validation layer (:mod:`teachrl.cli.validate`). A
    Ctrl-C the command does not report itself (:func:`interrupted`) still gets its one line."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from teachrl.cli.validate import check_options, release_outputs

        try:
            check_options(kwargs, getattr(fn, "option_rules", None))
            return fn(*args, **kwargs)
        except (UserError, TaskDefinitionError) as exc:  # a user's task's mistake is input too
            typer.secho(f"error: {exc}", err=True, fg="red")
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            interrupted("stopped before it finished")
        finally:
            release_outputs()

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
        importlib.import_module(f"teachrl.cli.{name}")


_load_commands()


def usage_error_line(exc: Any) -> str:
    """A usage error of the parser (unknown option, missing value, ``--episodes ten``) as the one
    ``error:`` line every other mistake gets, keeping the parser's closest-option suggestion."""
    message = " ".join(str(exc.format_message()).split()).rstrip(".")
    ctx = getattr(exc, "ctx", None)
    where = f"{ctx.command_path}: " if ctx is not None else ""
    hint = f"; see '{ctx.command_path} --help'" if ctx is not None else ""
    return f"error: {where}{message}{hint}"


def _interrupt_on_sigterm() -> None:
    """SIGTERM (a scheduler, ``kill``) takes the same path as Ctrl-C: the commands that keep
    work on an interrupt (``learn``, ``teach``) keep it on a SIGTERM too."""

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    # Not the main thread (an embedding program): signals are left alone.
    with contextlib.suppress(ValueError):
        signal.signal(signal.SIGTERM, handler)


def _end_now(signum: int, frame: Any) -> None:
    """A further Ctrl-C or SIGTERM while a stopped command's process shuts down: it ends at
    once, with the command's 130 (its work is kept and said; only the interpreter's own
    clean-up is left, which a loaded machine can stretch to minutes)."""
    with contextlib.suppress(Exception):  # a stop that lands mid-write: that buffer is lost
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(130)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point. Every mistake a user can make ends the same way: one ``error:`` line on
    stderr and exit code 2, whether the parser finds it (an unknown option: typer's boxed panel
    is replaced by the line, with its suggestion) or a command does (a :class:`UserError`).
    Ctrl-C and SIGTERM exit with 130 after the command has said what it kept."""
    previous = signal.getsignal(signal.SIGTERM)
    _interrupt_on_sigterm()
    stopped = False
    try:
        _run(list(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:
        stopped = exc.code == 130
        raise
    finally:
        with contextlib.suppress(ValueError, TypeError):
            if stopped and argv is None:
                # The process ends now, having said what it kept: a second Ctrl-C or SIGTERM
                # while it shuts down must not change its status (raised there, it exited 143
                # or with a traceback), nor be ignored: a shutdown that is slow (the final
                # garbage collections of a heap as large as torch's, starved of CPU at a low
                # priority; a library's exit handler that waits) could then only be ended by
                # SIGKILL. It ends the process at once instead.
                for s in STOPS:
                    if signal.getsignal(s) is not signal.SIG_IGN:  # a background job's SIGINT
                        signal.signal(s, _end_now)
            else:
                signal.signal(signal.SIGTERM, previous)


def _run(args: list[str]) -> None:
    from typer._click.exceptions import ClickException, NoArgsIsHelpError

    command = typer.main.get_command(app)
    try:
        code = command.main(args=args, prog_name="teachrl", standalone_mode=False)
    except NoArgsIsHelpError:  # the help was printed when the error was made
        sys.exit(2)
    except ClickException as exc:
        typer.secho(usage_error_line(exc), err=True, fg="red")
        sys.exit(2)
    except UserError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        sys.exit(2)
    except (typer.Abort, KeyboardInterrupt):
        typer.secho("error: interrupted", err=True, fg="red")
        sys.exit(130)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    sys.exit(code if isinstance(code, int) else 0)
