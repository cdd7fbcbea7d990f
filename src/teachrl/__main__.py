"""The ``teachrl`` command's entry (also ``python -m teachrl``), before anything heavy is loaded.

Loading the commands (numpy, the simulators' and the speech stack's modules) takes a second or
more, and a Ctrl-C or SIGTERM meanwhile used to end in Python's traceback. Until they are
loaded, a stop ends the process with one line and exit code 130, as a stopped command does:
nothing has been done yet, so nothing is lost. After that, :func:`teachrl.cli.main` handles
stops itself.
"""

from __future__ import annotations

import os
import signal
from typing import Any

STOPPED = b"interrupted: stopped while starting, before doing anything\n"


def _stopped_while_starting(signum: int, frame: Any) -> None:
    os.write(2, STOPPED)
    os._exit(130)  # only imports were under way: no file is open, nothing to flush


def main() -> None:
    """Load the commands with stops answered in one line, then run the command."""
    held: dict[signal.Signals, Any] = {}
    for stop in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(stop)
        if handler is not signal.SIG_IGN:  # a background job's ignored Ctrl-C stays ignored
            held[stop] = signal.SIG_DFL if handler is None else handler
            signal.signal(stop, _stopped_while_starting)
    try:
        from teachrl.cli import main as run
    finally:
        for stop, handler in held.items():
            signal.signal(stop, handler)
    run()


if __name__ == "__main__":
    main()
