"""A second Ctrl-C or SIGTERM while a command writes what it keeps waits for the write."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from types import FrameType

import pytest

from teachrl.stopping import stops_held


def _as_ctrl_c(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt  # what the CLI makes of a SIGTERM


@pytest.mark.parametrize("then_stop", [True, False])
def test_a_stop_during_a_save_acts_after_it(tmp_path: Path, then_stop: bool) -> None:
    previous = signal.signal(signal.SIGTERM, _as_ctrl_c)
    try:
        out = tmp_path / "policy.json"

        def save() -> None:
            with stops_held(then_stop=then_stop):
                os.kill(os.getpid(), signal.SIGTERM)  # as if it came half-way through
                os.kill(os.getpid(), signal.SIGINT)
                out.write_text("whole")

        if then_stop:
            with pytest.raises(KeyboardInterrupt):
                save()
        else:
            save()  # stopping already: dropped
        assert out.read_text() == "whole"
        assert signal.getsignal(signal.SIGTERM) is _as_ctrl_c  # handed back
        with pytest.raises(KeyboardInterrupt):  # and it acts again outside
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs as the call returns
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_an_ignored_stop_stays_ignored() -> None:
    """A background job's SIGINT is ignored: a save must not make it a stop."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with stops_held():
            os.kill(os.getpid(), signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
