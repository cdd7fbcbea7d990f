"""Stopping a command without losing what it keeps: Ctrl-C and SIGTERM held while a file is
written (the CLI's commands and the terminal's ``teach`` share it)."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

STOPS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a command (Ctrl-C, a scheduler's or ``kill``'s SIGTERM)."""


@contextlib.contextmanager
def stops_held(then_stop: bool = True) -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM while the block writes what a command keeps (a policy, a
    checkpoint): a second Ctrl-C pressed while the first one's save is under way, or a
    scheduler's repeated SIGTERM, must not cut that save short and leave nothing. A stop that
    came meanwhile acts when the block has ended (``then_stop``: as a Ctrl-C; else it is
    dropped, for a command that is stopping already)."""
    came: list[int] = []
    try:
        previous = {s: signal.signal(s, lambda signum, frame: came.append(signum)) for s in STOPS}
    except ValueError:  # not the main thread (an embedding program): signals are its own
        previous = {}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if came and then_stop:
        raise KeyboardInterrupt
