"""Signals and deaths: Ctrl-C and SIGTERM keep the work, kill -9 loses nothing acknowledged.

The kill -9 runs use ``benchmarks/kill_runs.py`` (a few kills of each command here; the
benchmark does 20 of each); the rest signal ``learn`` and lock its store from outside.
"""

from __future__ import annotations

import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import kill_runs  # benchmarks/, on the path through tests/conftest.py
import pytest

TEACHRL = kill_runs.PYTHON


@pytest.mark.parametrize("command", list(kill_runs.KILLS))
def test_kill_9_at_random_points_loses_nothing(command: str, tmp_path: Path) -> None:
    tally = kill_runs.Tally(command)
    rng = random.Random(f"{command}-17")
    after_work = command in ("learn --store", "experiment paper", "teach")
    for _ in range(2):
        kill_runs.KILLS[command](tally, tmp_path, rng)
    # Kills come at random wall times: on a loaded machine both may come before the first
    # save, so a few more are made until one comes after it (each checked as the first).
    while after_work and not tally.after_save and tally.kills < 5:
        kill_runs.KILLS[command](tally, tmp_path, rng)
    assert (tally.orphans, tally.leftovers, tally.lost) == (0, 0, 0), tally.notes
    assert tally.kills >= 2
    if after_work:  # a kill after some work
        assert tally.after_save >= 1, "no kill came after the first save"


def test_a_save_killed_half_way_is_cleaned_by_the_next_run(tmp_path: Path) -> None:
    """A ``demos make`` killed inside its save leaves a staging directory; the next one
    beside it removes it (and keeps the staging of a live process)."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            # The dataset is staged and about to be renamed into place when it dies.
            "import os, time\n"
            "def stuck(source, target):\n"
            "    print('saving', flush=True)\n"
            "    time.sleep(60)\n"
            "os.replace = stuck\n"
            "from teachrl.cli import main\n"
            f"main(['demos', 'make', '--count', '2', '--out', {str(tmp_path / 'a')!r}])\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout is not None and holder.stdout.readline().strip() == "saving"
    holder.kill()
    holder.wait()
    left = kill_runs.staging_left(tmp_path)
    assert len(left) == 1 and left[0].is_dir()
    live = tmp_path / f".b.{os.getpid()}.0123abcd.tmp"  # this process is alive: kept
    live.mkdir()
    result = subprocess.run(
        [*TEACHRL, "demos", "make", "--count", "1", "--out", str(tmp_path / "b")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert kill_runs.staging_left(tmp_path) == [live]


def _learn(tmp_path: Path, *extra: str) -> list[str]:
    return [
        *TEACHRL,
        "learn",
        "--out",
        str(tmp_path / "p.json"),
        "--store",
        str(tmp_path / "s.sqlite"),
        "--demos",
        "1",
        "--condition",
        "hd-s-rl-fb",
        "--simulation-seconds",
        "1",
        "--practice-first",
        "1",
        "--checkpoint-every",
        "2",
        *extra,
    ]


def _wait_for(path: Path, timeout: float = 180.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.05)


def _meta(path: Path) -> dict[str, object]:
    meta: dict[str, object] = json.loads(path.read_text())["meta"]
    return meta


def _hears_ctrl_c() -> None:
    """Run in the child before it starts: a shell's background job ignores SIGINT, its children
    inherit that and Python then installs no Ctrl-C handler, so a suite started with ``&`` would
    test nothing here."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_while_the_commands_load_is_one_line(signum: int) -> None:
    """Loading the commands takes a second or more on a busy machine; a Ctrl-C then printed
    Python's traceback. The import is held at that point here, so the stop lands in it."""
    process = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "class Slow:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'teachrl.cli':\n"
            "            print('loading', flush=True)\n"
            "            time.sleep(60)\n"
            "sys.meta_path.insert(0, Slow())\n"
            "sys.argv = ['teachrl', 'learn', '--out', 'never.json']\n"
            "from teachrl.__main__ import main\n"
            "main()\n",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_hears_ctrl_c,
    )
    assert process.stdout is not None and process.stdout.readline().strip() == "loading"
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert err.splitlines() == ["interrupted: stopped while starting, before doing anything"]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_learn_keeps_its_policy_and_resumes(tmp_path: Path, signum: int) -> None:
    out = tmp_path / "p.json"
    process = subprocess.Popen(
        _learn(tmp_path, "--episodes", "100000"),
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_hears_ctrl_c,
    )
    _wait_for(out)
    time.sleep(0.5)
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    (line,) = err.strip().splitlines()
    assert line.startswith("interrupted: the policy after") and "--resume" in line
    done = _meta(out)["episodes_done"]
    assert isinstance(done, int) and done >= 2 and _meta(out)["complete"] is False
    assert f"after {done} of 100000 episodes" in line

    listed = subprocess.run(
        [*TEACHRL, "sessions", "list", "--json", "--store", str(tmp_path / "s.sqlite")],
        capture_output=True,
        text=True,
        check=True,
    )
    (session,) = json.loads(listed.stdout)
    assert session["status"] == "interrupted" and session["episodes"] >= done

    # The same command without --resume would throw the episodes away: refused, file kept.
    kept = out.read_bytes()
    fresh = subprocess.run(_learn(tmp_path, "--episodes", "5"), capture_output=True, text=True)
    assert fresh.returncode == 2 and "add --resume" in fresh.stderr, fresh.stderr
    assert out.read_bytes() == kept

    resumed = subprocess.run(
        _learn(tmp_path, "--episodes", str(done + 3), "--resume"), capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr
    assert _meta(out)["complete"] is True and _meta(out)["episodes_done"] == done + 3
    listed = subprocess.run(
        [*TEACHRL, "sessions", "list", "--json", "--store", str(tmp_path / "s.sqlite")],
        capture_output=True,
        text=True,
        check=True,
    )
    newest, _ = json.loads(listed.stdout)
    assert (newest["status"], newest["episodes"]) == ("finished", 3)


def test_ctrl_c_before_the_first_episode_says_that_nothing_was_saved(tmp_path: Path) -> None:
    """Interrupted in its practice before the first real episode, learn says so in one line
    (it used to exit 130 without a word)."""
    process = subprocess.Popen(
        _learn(tmp_path, "--episodes", "5", "--practice-first", "30000"),
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_hears_ctrl_c,
    )
    _wait_for(tmp_path / "s.sqlite")  # the session is open: learning has begun
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    (line,) = err.strip().splitlines()
    assert line.startswith("interrupted: no episode ended, nothing was saved"), line
    assert not (tmp_path / "p.json").exists()


def test_ctrl_c_in_an_experiment_says_what_is_kept(tmp_path: Path) -> None:
    """``experiment paper`` stopped by Ctrl-C ends in one line that says its finished
    repetitions are kept and the same command resumes (it used to exit 130 without a word),
    at once: it used to wait for the repetitions running, minutes on Fetch, and keep nothing
    of them."""
    out = tmp_path / "exp"
    process = subprocess.Popen(
        kill_runs.experiment_args(out, episodes=400),  # repetitions far longer than the wait
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_hears_ctrl_c,
    )
    _wait_for(out / "experiment.json")
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    asked = time.monotonic()
    _, err = process.communicate(timeout=120)
    assert time.monotonic() - asked < 10, "it waited for the repetitions in progress"
    assert process.returncode == 130, err
    last = err.strip().splitlines()[-1]
    # None had finished (they are far longer than the wait): it says so, not "are kept", and
    # that the same command starts it again (there is nothing to resume).
    assert last == f"interrupted: no repetition had finished, none is kept in {out}; run the " + (
        "same command again to start it"
    ), err


SLOW_SHUTDOWN = """\
import atexit, sys, time
from teachrl.cli import app, interrupted, main

@app.command("wait")
def wait() -> None:
    try:
        print("working", flush=True)
        time.sleep(600)
    except KeyboardInterrupt:
        interrupted("nothing to keep")

def slow_exit() -> None:  # the interpreter's clean-up, stretched
    print("shutting down", flush=True)
    time.sleep(600)

atexit.register(slow_exit)
sys.argv = ["teachrl", "wait"]
main()
"""


@pytest.mark.parametrize("second", [signal.SIGTERM, signal.SIGINT])
def test_a_second_stop_ends_a_slow_shutdown_at_once(second: int) -> None:
    """A stopped command whose process is slow to end (``experiment peers`` once said it was
    interrupted and stayed over a minute) ends at a second Ctrl-C or SIGTERM, still with 130:
    every stop after the first was ignored, so only SIGKILL ended it. An exit handler that
    sleeps holds the shutdown here."""
    process = subprocess.Popen(
        [sys.executable, "-c", SLOW_SHUTDOWN],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_hears_ctrl_c,
    )
    try:
        assert process.stdout is not None and process.stdout.readline().strip() == "working"
        process.send_signal(signal.SIGINT)
        assert process.stdout.readline().strip() == "shutting down"
        process.send_signal(second)
        _, err = process.communicate(timeout=30)  # the old code slept its 600 s
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 130
    assert err.splitlines() == ["interrupted: nothing to keep"]


def test_a_store_locked_by_another_program_is_waited_for(tmp_path: Path) -> None:
    """Another program holds the store's write lock longer than SQLite's busy timeout: learn
    waits for it and records everything, instead of dying with what it learned."""
    store = tmp_path / "s.sqlite"
    first = subprocess.run(_learn(tmp_path, "--episodes", "1"), capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    (tmp_path / "p.json").unlink()
    locker = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sqlite3, sys, time\n"
            f"c = sqlite3.connect({str(store)!r}, isolation_level=None)\n"
            "c.execute('BEGIN EXCLUSIVE')\n"
            "print('locked', flush=True)\n"
            "time.sleep(7)\n"
            "c.execute('COMMIT')\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert locker.stdout is not None and locker.stdout.readline().strip() == "locked"
    result = subprocess.run(_learn(tmp_path, "--episodes", "4"), capture_output=True, text=True)
    locker.wait()
    assert result.returncode == 0, result.stderr
    conn = sqlite3.connect(store)
    try:
        counts = conn.execute("SELECT session_id, COUNT(*) FROM episodes GROUP BY 1").fetchall()
    finally:
        conn.close()
    assert counts == [(1, 1), (2, 4)]
