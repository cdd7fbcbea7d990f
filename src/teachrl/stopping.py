"""Stopping a command without losing what it keeps: Ctrl-C and SIGTERM held while a file is
written (the CLI's commands and the terminal's ``teach`` share it)."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from typing import Any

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
    previous: dict[signal.Signals, Any] = {}

    def hold(signum: int, frame: object) -> None:
        came.append(signum)

    try:
        with _blocked():  # a stop between two swaps would leave one swapped for good
            try:
                for s in STOPS:
                    handler = signal.getsignal(s)
                    if handler is not signal.SIG_IGN:  # ignored (a background job's SIGINT)
                        previous[s] = handler
                        signal.signal(s, hold)
            except ValueError:  # not the main thread (an embedding program): its own signals
                pass
        yield
    finally:
        with _blocked():  # one that came meanwhile goes to the handler handed back
            for s, handler in previous.items():
                signal.signal(s, handler)
    if came and then_stop:
        raise KeyboardInterrupt


@contextlib.contextmanager
def _blocked() -> Iterator[None]:
    """The stops held by the kernel for the block (delivered when it ends)."""
    before = signal.pthread_sigmask(signal.SIG_BLOCK, STOPS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)
