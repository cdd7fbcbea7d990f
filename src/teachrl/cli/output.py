"""Where the commands print their tables."""

from __future__ import annotations

from rich.console import Console

LOG_WIDTH = 200
"""Columns of a table printed to a pipe or a file: rich would take 80 and cut the cells."""


def table_console() -> Console:
    """A console for a command's tables on standard output: the terminal's width on a
    terminal; elsewhere (``| tee log``, a file) wide enough that no header or cell is cut."""
    console = Console()
    return console if console.is_terminal else Console(width=LOG_WIDTH)
