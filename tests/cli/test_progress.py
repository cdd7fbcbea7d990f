"""The progress display: a bar on a terminal, a plain line now and then in a log."""

from __future__ import annotations

import io

from rich.console import Console

from teachrl.cli.progress import LOG_EVERY, progress_bar


def test_a_log_gets_a_line_every_so_often_and_no_blank_line() -> None:
    out = io.StringIO()
    now = [0.0]
    log = Console(file=out, force_terminal=False, width=200)
    with progress_bar(log, 10, "learning", clock=lambda: now[0]) as update:
        update("success 10%")  # at once: nothing yet
        now[0] = LOG_EVERY + 1
        update("success 20%")
        now[0] += 1
        update("success 30%")  # too soon after the last line
        now[0] += LOG_EVERY
        update("success 90%", 9)
        now[0] += 1
        update("success 100%")  # too soon, but the last: a log must not end at 9/10
    assert out.getvalue().splitlines() == [
        f"learning: 2/10 success 20% ({LOG_EVERY + 1:.0f} s)",
        f"learning: 9/10 success 90% ({2 * LOG_EVERY + 2:.0f} s)",
        f"learning: 10/10 success 100% ({2 * LOG_EVERY + 3:.0f} s)",
    ]


def test_a_total_learned_later_is_shown() -> None:
    out = io.StringIO()
    now = [0.0]
    with progress_bar(
        Console(file=out, width=200), None, "methods", clock=lambda: now[0]
    ) as update:
        now[0] = LOG_EVERY
        update("tqc #1 done", 1, 4)
    assert out.getvalue() == f"methods: 1/4 tqc #1 done ({LOG_EVERY:.0f} s)\n"


def test_a_terminal_bar_leaves_nothing_behind() -> None:
    out = io.StringIO()
    bar = Console(file=out, force_terminal=True, width=100)
    with progress_bar(bar, 3, "evaluating") as update:
        for _ in range(3):
            update("success")
    drawn = out.getvalue()
    assert "evaluating" in drawn  # the bar was drawn
    assert "evaluating" not in drawn.split("\x1b[2K")[-1]  # transient: erased
