"""The one progress display of long commands (``learn``, ``evaluate``, ``experiment``, ``run``).

On a terminal it is a rich bar that goes away when the work ends. Anywhere else (``make run |
tee log``, a scheduler's log) a bar would be drawn once, as a blank line, and the log would stay
silent for minutes; there, a plain line says how far the work is every :data:`LOG_EVERY`
seconds, so a short command prints nothing extra and a long one shows it is alive.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

LOG_EVERY = 30.0
"""Seconds between progress lines when the output is not a terminal."""

#: ``update(info, done=None, total=None)``: one more step (or ``done`` steps in all, of
#: ``total`` when it has become known), and what to show beside the count.
Update = Callable[..., None]


@contextmanager
def progress_bar(
    console: Console,
    total: int | None,
    label: str,
    remaining: bool = False,
    clock: Callable[[], float] = time.monotonic,
) -> Iterator[Update]:
    """A progress display of ``total`` steps (None: not known yet) on ``console``; yields
    ``update``. ``remaining``: also show the estimated time left (on a terminal)."""
    if console.is_terminal:
        columns: list[ProgressColumn] = [
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
        ]
        if remaining:
            columns.append(TimeRemainingColumn())
        with Progress(*columns, console=console, transient=True) as bar:
            task_id = bar.add_task(label, total=total, info="")

            def draw(info: str = "", done: int | None = None, total: int | None = None) -> None:
                if done is None:
                    bar.update(task_id, advance=1, info=info)
                else:  # total None: rich keeps the one it has
                    bar.update(task_id, completed=done, total=total, info=info)

            yield draw
        return
    start = last = clock()
    count, of = 0, total

    def log(info: str = "", done: int | None = None, total: int | None = None) -> None:
        nonlocal count, of, last
        count = count + 1 if done is None else done
        of = total or of
        now = clock()
        if now - last >= LOG_EVERY or (of and count >= of):  # the last one always shows
            last = now
            shown = f"{count}/{of}" if of else str(count)
            console.print(
                " ".join(p for p in (f"{label}: {shown}", info, f"({now - start:.0f} s)") if p)
            )

    yield log
