"""kill -9 at random points of the long commands: what survives, what is left behind.

For each of ``learn --store``, ``teach``, ``experiment paper`` and ``demos make`` it starts the
command with a tiny budget, kills it with SIGKILL after a random delay, runs it (or the next
one) again, and checks:

- no orphan process: every process the command had started is gone within a few seconds;
- no leftover staging file: after the next run, no ``.<name>.<pid>.<hex>.tmp`` file or
  directory remains;
- nothing acknowledged is lost: every finished episode and feedback event the command had
  reported (the checkpoint's episode count for ``learn``; what the live view was about to
  show for ``teach``; each repetition file for ``experiment paper``) is in the records after.

``python benchmarks/kill_runs.py --times 20`` prints one row per command with the counts of
kills, orphans, leftovers and losses (the issue's target: 20 kills each, all counts 0);
``tests/cli/test_kill.py`` runs a few of each in the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import teachrl
from teachrl.storage.files import STAGING

PYTHON = [sys.executable, "-c", "from teachrl.cli import main; main()"]
"""The ``teachrl`` command, as this interpreter runs it (works from a checkout)."""
# The children import the same teachrl as this process, whatever their working directory.
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(Path(teachrl.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]
)

TEACH_HARNESS = r"""
import sys
from pathlib import Path
import numpy as np
from rich.console import Console
from teachrl.session.terminal import TeachConfig, teach
from teachrl.storage import sessions
from teachrl.tasks import get_task
from teachrl.teachers.simulated import make_simulated_teacher

# Print what was acknowledged the moment the recorder returns: the live view shows an event and
# the summary an episode only after this, so they are what the teacher has seen.
step, episode = sessions.SessionRecorder.on_step, sessions.SessionRecorder.on_episode
def on_step(self, report):
    step(self, report)
    if report.events:
        print("events", self.session_id, self.events, flush=True)
def on_episode(self, report):
    episode(self, report)
    print("episode", self.session_id, report.episode, flush=True)
sessions.SessionRecorder.on_step, sessions.SessionRecorder.on_episode = on_step, on_episode

store, out, episodes = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
task = get_task("pickplace")
# Answers in 10 ms: the terminal paces the robot clock, a simulated person's stated answer time
# (1.5 s) included, to the wall clock, and the kills want episodes finished within seconds.
options = {"rate": 3.0, "answer_time": 0.01, "answer_per_bit": 0.0}
teacher = make_simulated_teacher(task, np.random.default_rng(1), options)
config = TeachConfig(episodes=episodes, demos=1, out=out, store=store, speed=100.0, steps=60,
                     seed=2, ask_timeout=0.05)
teach(config, console=Console(file=open("/dev/null", "w")), teacher=teacher)
"""


@dataclass
class Tally:
    """What the kills of one command found."""

    command: str
    kills: int = 0
    orphans: int = 0
    leftovers: int = 0
    lost: int = 0
    after_save: int = 0
    """Kills that came after the run had saved something to resume from (a checkpoint, a
    repetition's file), so that resuming was tested, not only a clean start."""
    notes: list[str] = field(default_factory=list)

    def row(self) -> str:
        return (
            f"{self.command:<20} {self.kills:>5} {self.orphans:>8} {self.leftovers:>10} "
            f"{self.lost:>5}"
        )


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (Linux /proc)."""
    found: set[int] = set()
    todo = [pid]
    while todo:
        parent = todo.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                children = (task / "children").read_text().split()
            except OSError:
                continue
            for child in map(int, children):
                if child not in found:
                    found.add(child)
                    todo.append(child)
    return found


def alive(pids: set[int], timeout: float = 5.0) -> set[int]:
    """Those of ``pids`` still running after ``timeout`` seconds (zombies count as gone)."""
    deadline = time.monotonic() + timeout
    left = set(pids)
    while left and time.monotonic() < deadline:
        for pid in list(left):
            try:
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                state = "X"
            if state in ("Z", "X"):
                left.discard(pid)
        if left:
            time.sleep(0.1)
    return left


def kill_after(
    args: list[str],
    delay: float,
    cwd: Path,
    saved: Callable[[], bool] | None = None,
    **popen: object,
) -> tuple[str, set[int]]:
    """Run ``args``, SIGKILL it after ``delay`` s (counted from when ``saved()`` first holds,
    when given: the run has saved something to resume from, or up to :data:`SAVE_WAIT` s);
    its stdout so far and the processes it had started that outlived it."""
    process = subprocess.Popen(
        args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, **popen
    )  # type: ignore[call-overload]
    children: set[int] = set()
    give_up = time.monotonic() + SAVE_WAIT
    while saved is not None and not saved() and time.monotonic() < give_up:
        if process.poll() is not None:
            break
        children |= descendants(process.pid)
        time.sleep(0.05)
    end = time.monotonic() + delay
    while time.monotonic() < end and process.poll() is None:
        children |= descendants(process.pid)
        time.sleep(0.05)
    children |= descendants(process.pid)
    process.send_signal(signal.SIGKILL)
    output, _ = process.communicate()
    return output, alive(children)


SAVE_WAIT = 120.0
"""Longest :func:`kill_after` waits for a run's first save."""


def staging_left(directory: Path) -> list[Path]:
    """The temporary files and directories under ``directory``."""
    return [p for p in directory.rglob(".*") if STAGING.match(p.name)]


def db_counts(store: Path) -> tuple[str, dict[int, int], dict[int, int]]:
    """integrity_check, episodes per session and events per session."""
    if not store.exists():
        return "ok", {}, {}
    conn = sqlite3.connect(store)
    try:
        check = conn.execute("PRAGMA integrity_check").fetchone()[0]
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master")}
        if "episodes" not in tables:  # killed before its schema was committed
            return check, {}, {}
        episodes = dict(conn.execute("SELECT session_id, COUNT(*) FROM episodes GROUP BY 1"))
        events = dict(conn.execute("SELECT session_id, COUNT(*) FROM events GROUP BY 1"))
    finally:
        conn.close()
    return check, episodes, events


def kill_learn(tally: Tally, work: Path, rng: random.Random) -> None:
    """``learn --store`` with feedback and practice, killed; the checkpoint's episodes must be
    in the store, and the next ``--resume`` must start from them."""
    store, out = work / "s.sqlite", work / "p.json"
    args = [*PYTHON, "learn", "--out", str(out), "--store", str(store), "--episodes", "100000",
            "--demos", "1", "--condition", "hd-s-rl-fb", "--simulation-seconds", "1",
            "--checkpoint-every", "3"]  # fmt: skip
    # Every other kill waits for the first checkpoint, so that resuming is tried every time.
    wait = out.exists if tally.kills % 2 == 0 else None
    _, orphans = kill_after(args, rng.uniform(0.0, 2.0) if wait else rng.uniform(1.5, 5.0),
                            work, wait)  # fmt: skip
    tally.kills += 1
    tally.orphans += len(orphans)
    tally.after_save += out.exists()
    check, episodes, _ = db_counts(store)
    if check != "ok":
        tally.lost += 1
        tally.notes.append(f"learn: store {check}")
    episodes_option = args.index("--episodes") + 1
    if out.exists():
        # The checkpoint is written after the store commits its episodes: the killed run's
        # session (the newest) holds at least as many.
        meta = json.loads(out.read_text())["meta"]
        recorded = episodes[max(episodes)] if episodes else 0
        if meta["episodes_done"] > recorded:
            tally.lost += 1
            tally.notes.append(f"learn: checkpoint {meta['episodes_done']} > stored {recorded}")
        # The next run resumes and finishes: the leftovers of the killed one must go.
        done = meta["episodes_done"]
        args[episodes_option] = str(done + 2)
        result = subprocess.run([*args, "--resume"], cwd=work, capture_output=True, text=True)
        if result.returncode != 0:
            tally.lost += 1
            tally.notes.append(f"learn --resume: {result.stderr.strip()[-200:]}")
        else:
            after = json.loads(out.read_text())["meta"]
            _, resumed, _ = db_counts(store)  # the resumed run is the newest session
            ran = resumed[max(resumed)] if resumed else 0
            if not after.get("complete") or after["episodes_done"] != done + 2 or ran != 2:
                tally.lost += 1
                tally.notes.append(
                    f"learn --resume did not continue from {done}: {after}, ran {ran} episodes"
                )
        out.unlink()
    else:  # killed before its first checkpoint: a fresh short run must still clean up
        args[episodes_option] = "2"
        subprocess.run(args, cwd=work, capture_output=True)
        out.unlink(missing_ok=True)
    tally.leftovers += len(staging_left(work))


def kill_teach(tally: Tally, work: Path, rng: random.Random) -> None:
    """``teach`` (with a simulated teacher instead of the keys), killed; every episode and
    event it acknowledged must be in the store."""
    store, out = work / "teach.sqlite", work / "taught.json"
    args = [sys.executable, "-c", TEACH_HARNESS, str(store), str(out), "40"]
    output, orphans = kill_after(args, rng.uniform(2.0, 6.0), work)
    tally.kills += 1
    tally.orphans += len(orphans)
    check, episodes, events = db_counts(store)
    acked_episodes: dict[int, int] = {}
    acked_events: dict[int, int] = {}
    for line in output.splitlines():
        kind, session, count = line.split()
        if kind == "episode":
            acked_episodes[int(session)] = int(count) + 1
        elif kind == "events":
            acked_events[int(session)] = int(count)
    tally.after_save += bool(acked_episodes)  # it had written episodes before it died
    lost = check != "ok"
    for session, count in acked_episodes.items():
        lost |= episodes.get(session, 0) < count
    for session, count in acked_events.items():
        lost |= events.get(session, 0) < count
    if lost:
        tally.lost += 1
        tally.notes.append(f"teach: acked {acked_episodes} {acked_events}, stored {episodes}")
    if out.exists():
        json.loads(out.read_text())  # the checkpoint is whole (atomic), or this raises
    # The next session, a short one, saves to the same file: what the killed one left goes.
    subprocess.run([*args[:-1], "1"], cwd=work, capture_output=True)
    tally.leftovers += len(staging_left(work))


def experiment_args(out: Path, episodes: int) -> list[str]:
    """A small ``experiment paper`` into ``out``: two repetitions of two conditions, on a pool
    of 2."""
    return [*PYTHON, "experiment", "paper", "--env", "kinematic", "--out", str(out),
            "--reps", "2", "--episodes", str(episodes), "--demos", "1", "--test-episodes", "3",
            "--simulation-seconds", "1", "--conditions", "rl,hd-s-rl",
            "--workers", "2"]  # fmt: skip


def kill_experiment(tally: Tally, work: Path, rng: random.Random) -> None:
    """``experiment paper`` on a pool of 2, its main process killed; its workers must end, and
    the rerun must keep every repetition file written before the kill."""
    out = work / "exp"
    args = experiment_args(out, episodes=4)

    def saved() -> bool:
        return any((out / "reps").glob("*.json"))

    # Every other kill waits for the first repetition's file, so that keeping it is tried.
    wait = saved if tally.kills % 2 == 0 else None
    _, orphans = kill_after(args, rng.uniform(0.0, 2.0) if wait else rng.uniform(1.0, 8.0),
                            work, wait)  # fmt: skip
    tally.kills += 1
    tally.orphans += len(orphans)
    tally.after_save += saved()
    if orphans:
        tally.notes.append(f"experiment: {len(orphans)} processes outlived their parent")
        for pid in orphans:
            os.kill(pid, signal.SIGKILL)
    before = {p.name: p.read_bytes() for p in (out / "reps").glob("*.json")}
    result = subprocess.run(args, cwd=work, capture_output=True, text=True)
    after = {p.name: p.read_bytes() for p in (out / "reps").glob("*.json")}
    if result.returncode != 0 or len(after) != 4 or any(after[k] != v for k, v in before.items()):
        tally.lost += 1
        tally.notes.append(f"experiment rerun: rc {result.returncode} {result.stderr[-200:]}")
    tally.leftovers += len(staging_left(work))
    subprocess.run(["rm", "-rf", str(out)])


def kill_demos(tally: Tally, work: Path, rng: random.Random) -> None:
    """``demos make`` killed; the next ``demos make`` beside it must leave no staging."""
    n = tally.kills
    args = [*PYTHON, "demos", "make", "--count", "40", "--out", str(work / f"d{n}")]
    _, orphans = kill_after(args, rng.uniform(0.8, 4.0), work)
    tally.kills += 1
    tally.orphans += len(orphans)
    result = subprocess.run(
        [*PYTHON, "demos", "make", "--count", "1", "--out", str(work / f"next{n}")],
        cwd=work,
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        tally.lost += 1
        tally.notes.append(f"demos make after a kill: {result.stderr[-200:]}")
    tally.leftovers += len(staging_left(work))


KILLS: dict[str, Callable[[Tally, Path, random.Random], None]] = {
    "learn --store": kill_learn,
    "teach": kill_teach,
    "experiment paper": kill_experiment,
    "demos make": kill_demos,
}


def run(times: int, seed: int, only: list[str] | None = None) -> Iterator[Tally]:
    """``times`` kills of each command (or of those in ``only``); one tally each, yielded as
    each command is done."""
    rng = random.Random(seed)
    for name, kill in KILLS.items():
        if only and name not in only:
            continue
        tally = Tally(name)
        with tempfile.TemporaryDirectory(prefix="teachrl-kill-") as tmp:
            for _ in range(times):
                kill(tally, Path(tmp), rng)
        yield tally


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--times", type=int, default=20, help="kills per command")
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill times")
    parser.add_argument("--only", action="append", help="one command (repeatable)")
    options = parser.parse_args()
    start = time.monotonic()
    print(f"{'command':<20} {'kills':>5} {'orphans':>8} {'leftovers':>10} {'lost':>5}")
    for tally in run(options.times, options.seed, options.only):
        print(tally.row(), flush=True)
        for note in tally.notes:
            print(f"  {note}")
    print(f"({time.monotonic() - start:.0f} s)")


if __name__ == "__main__":
    main()
