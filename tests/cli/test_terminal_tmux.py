"""The terminal modes driven as a person would, through a real terminal: tmux send-keys.

``teachrl teach`` and ``teachrl demos record`` run in a detached tmux session of their own
(a private server socket, so nothing else is touched); keys are sent with ``send-keys`` and the
screen read back with ``capture-pane``.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from teachrl.session.panels import ASK_TEXT
from teachrl.storage.sessions import list_sessions, load_session

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


def teachrl_command() -> str:
    script = Path(sys.executable).parent / "teachrl"
    if script.exists():
        return shlex.quote(str(script))
    return f"{shlex.quote(sys.executable)} -c 'from teachrl.cli import main; main()'"


class Terminal:
    """One command at a time, each in a detached tmux session of its own."""

    def __init__(self, socket: str, cwd: Path) -> None:
        self.socket = socket
        self.cwd = cwd
        self.session = ""
        self.started = 0

    def tmux(self, *args: str) -> str:
        return self.run_tmux(*args).stdout

    def run_tmux(self, *args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            ["tmux", "-L", self.socket, *args], capture_output=True, text=True, timeout=10
        )

    def start(self, args: str) -> None:
        """Run ``teachrl ARGS`` in a new session, and end the one before.

        The new session starts before the old one is killed, so the server always has one (a
        server left with none exits, and a client that reaches it as it goes can fail), and it
        is checked to exist: a test once read an empty screen for 90 s, from a session that had
        either never started or closed early, which the old 60 s pane could not tell apart.
        """
        # `sleep` keeps the pane (and its last screen) after the command exits, longer than
        # any wait below, so a failure shows what the command said.
        command = f"cd {shlex.quote(str(self.cwd))} && {teachrl_command()} {args}; sleep 600"
        before = self.session
        self.started += 1
        self.session = f"t{self.started}"
        for _ in range(3):
            made = self.run_tmux(
                "new-session", "-d", "-s", self.session, "-x", "160", "-y", "50", command
            )
            if self.run_tmux("has-session", "-t", self.session).returncode == 0:
                break
            time.sleep(0.5)
        else:
            raise AssertionError(f"tmux did not start the session: {made.stderr.strip()}")
        if before:
            self.tmux("kill-session", "-t", before)

    def keys(self, *keys: str) -> None:
        self.tmux("send-keys", "-t", self.session, *keys)

    def screen(self, *options: str) -> str:
        return self.tmux("capture-pane", "-p", *options, "-t", self.session)

    def wait_for(
        self, *texts: str, timeout: float = 30.0, between: Callable[[], None] | None = None
    ) -> str:
        """The first screen that shows every one of ``texts``; a screen read while the panel
        is being redrawn may hold only part of it, so texts wanted together are asked together.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            screen = self.screen()
            if all(text in screen for text in texts):
                return screen
            if between is not None:
                between()
            time.sleep(0.2)
        raise AssertionError(f"{texts!r} never appeared together; the screen was:\n{self.screen()}")


@pytest.fixture
def terminal(tmp_path: Path) -> Iterator[Terminal]:
    term = Terminal(f"teachrl-test-{os.getpid()}-{time.monotonic_ns()}", tmp_path)
    try:
        yield term
    finally:
        term.tmux("kill-server")


def test_teach_asks_hears_and_saves_the_policy(terminal: Terminal, tmp_path: Path) -> None:
    out, store = tmp_path / "taught.json", tmp_path / "sessions.sqlite"
    terminal.start(
        f"teach --demos 0 --episodes 1 --steps 25 --speed 1 --ask-timeout 4 "
        f"--out {out} --store {store}"
    )
    # Knowing nothing, the robot asks at once, saying about which r-state.
    assert "(here: " in terminal.wait_for(ASK_TEXT)
    terminal.keys("/blorp", "Enter")
    terminal.wait_for("'blorp' is not in the vocabulary")
    terminal.keys("d")
    terminal.wait_for("'d (right)' -> command move(right)")
    terminal.wait_for("r-action move(right)  (asked)", "keys:", "w forward")
    # Answer every further question with "down" until the episode is over and saved.
    terminal.wait_for("policy saved to", timeout=90, between=lambda: terminal.keys("f"))
    final = terminal.screen()
    assert "teaching session" in final and "session 1 recorded" in final
    doc = json.loads(out.read_text())
    assert doc["format"] == "teachrl-policy" and doc["meta"]["condition"] == "teach"
    (row,) = list_sessions(store)
    session = load_session(row["id"], store)
    (episode,) = session["episodes"]
    assert episode["interventions"].get("asked", 0) >= 1
    assert "blorp" in [v["text"] for v in session["events"]]
    # --resume teaches one episode more: the policy counts both, and keeps where it came from.
    terminal.start(
        f"teach --episodes 1 --steps 10 --speed 1 --ask-timeout 1 --out {out} --resume "
        f"--store {store}"
    )
    terminal.wait_for("policy saved to", timeout=90, between=lambda: terminal.keys("f"))
    meta = json.loads(out.read_text())["meta"]
    assert (meta["episodes"], meta["taught_from"]) == (2, "0 demos"), meta


def test_demos_record_saves_what_the_keys_did(terminal: Terminal, tmp_path: Path) -> None:
    from teachrl.storage.datasets import load_demonstrations

    out = tmp_path / "mine"
    terminal.start(f"demos record --out {out} --count 1 --steps 50")
    terminal.wait_for("demonstration 1/1")
    for key in "ffff":
        terminal.keys(key)
        time.sleep(0.15)
    terminal.wait_for("step 4")
    terminal.keys("c")  # grab (nothing there, but it is a step)
    terminal.wait_for("step 5")
    terminal.keys("x")  # stop: the demonstration ends and is kept
    terminal.wait_for("saved to", timeout=60)
    (trace,) = load_demonstrations(out)
    assert len(trace.actions) == 5
    assert all(a[2] < 0 for a in trace.actions[:4])  # four moves down
    assert trace.actions[4][3] < 0  # then the gripper closed


def test_demos_record_stopped_by_ctrl_c_says_what_it_kept(
    terminal: Terminal, tmp_path: Path
) -> None:
    """Ctrl-C after the first of two demonstrations: it is saved, and the command says it was
    stopped (it printed the usual line and exited 0)."""
    out = tmp_path / "mine"
    terminal.start(f"demos record --out {out} --count 2 --steps 50; echo exit=$?")
    terminal.wait_for("demonstration 1/2")
    terminal.keys("f")
    terminal.wait_for("step 1")
    terminal.keys("x")  # stop: the first demonstration is kept
    terminal.wait_for("demonstration 2/2")
    terminal.keys("C-c")
    screen = terminal.wait_for("exit=", timeout=60)
    assert f"interrupted: 1 of 2 saved to {out}" in " ".join(screen.split()), screen
    assert "exit=130" in screen


def test_teach_from_a_policy_stopped_by_ctrl_c_names_the_command_that_goes_on(
    terminal: Terminal, tmp_path: Path
) -> None:
    """Its advice was "the same command and --resume", which --resume refuses while --policy is
    given: the advice now drops --policy, and the advised command goes on teaching."""
    start, out, store = tmp_path / "start.json", tmp_path / "more.json", tmp_path / "s.sqlite"
    learn = f"learn --episodes 1 --demos 1 --no-record --out {start}".split()
    subprocess.run(
        [sys.executable, "-c", "from teachrl.cli import main; main()", *learn],
        check=True,
        capture_output=True,
    )
    terminal.start(
        f"teach --policy {start} --episodes 3 --steps 25 --speed 1 --ask-timeout 4 "
        f"--out {out} --store {store}; echo exit=$?"
    )
    terminal.wait_for("keys:", timeout=60)
    terminal.keys("C-c")
    terminal.wait_for("exit=", timeout=60)
    screen = " ".join(terminal.screen("-J").split())
    assert "exit=130" in screen and "without --policy, and --resume" in screen, screen
    terminal.start(
        f"teach --episodes 1 --steps 10 --speed 1 --ask-timeout 1 --out {out} --resume "
        f"--store {store}"
    )
    terminal.wait_for("policy saved to", timeout=90, between=lambda: terminal.keys("f"))


def test_teach_of_a_task_without_a_demonstrator_names_teachs_own_way_on(
    terminal: Terminal, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The README's corridor has no scripted demonstrator; the advice was learn's
    (--demos-from, other conditions), options teach does not have."""
    examples = Path(__file__).parents[2] / "examples"
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(examples), os.environ.get("PYTHONPATH", "")])
    )
    monkeypatch.setenv("TEACHRL_TASKS", "corridor_task:CorridorTask")
    terminal.start(f"teach --task corridor --episodes 1 --out {tmp_path / 'c.json'}; echo exit=$?")
    terminal.wait_for("exit=", timeout=60)
    screen = " ".join(terminal.screen("-J").split())
    assert "exit=2" in screen and "has no scripted demonstrator: give --demos 0" in screen, screen
    assert "--demos-from DIR (recorded" not in screen  # learn's advice
