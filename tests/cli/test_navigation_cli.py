"""The navigation task through the command line, on tiny budgets: learn, evaluate (with a video
and a person's room file), demos make / show, policy show, experiment paper; bad rooms fail in
one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from teachrl.cli import app

runner = CliRunner()
ROOM = Path(__file__).parents[2] / "examples" / "rooms" / "lab.yaml"


@pytest.fixture(autouse=True)
def user_dirs(tmp_path, monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))


def invoke(*args: str | Path):  # type: ignore[no-untyped-def]
    return runner.invoke(app, [str(a) for a in args])


def test_learn_evaluate_video_and_show(tmp_path: Path) -> None:
    policy = tmp_path / "nav.json"
    result = invoke(
        "learn",
        "--task",
        "navigation",
        "--env",
        "practice",
        "--rooms",
        "plain",
        "--episodes",
        "3",
        "--demos",
        "2",
        "--no-record",
        "--out",
        policy,
    )
    assert result.exit_code == 0, result.output
    assert json.loads(policy.read_text())["task"] == "navigation"
    video = tmp_path / "out.gif"
    result = invoke(
        "evaluate",
        "--policy",
        policy,
        "--task",
        "navigation",
        "--env",
        "irsim",
        "--rooms",
        ROOM,
        "--episodes",
        "1",
        "--video",
        video,
        "--json",
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout.strip().splitlines()[-1])["episodes"] == 1
    assert video.stat().st_size > 1000
    result = invoke("policy", "show", policy, "--task", "navigation")
    assert result.exit_code == 0 and "doors_detected" in result.output
    # teach takes the task from the policy, as evaluate does: --rooms is navigation's option,
    # so the one refusal left is that no terminal is here to teach from.
    result = invoke("teach", "--policy", policy, "--rooms", "plain")
    assert result.exit_code == 2 and "terminal" in result.output, result.output
    # The room file is the room: with a closet built onto its door (too shallow to be past
    # it) nobody gets out; with the doorway walled up, or no door marked, it is refused.
    plan = ROOM.read_text()

    def with_wall(name: str, vertices: str) -> Path:
        path = tmp_path / name
        wall = f"  - shape: {{name: linestring, vertices: {vertices}}}\n"
        path.write_text(plan.replace("\nexits:", "\n" + wall + "exits:"))
        return path

    closet = with_wall("closet.yaml", "[[6.0, 2.5], [6.2, 2.5], [6.2, 4.5], [6.0, 4.5]]")
    args = ["evaluate", "--policy", policy, "--task", "navigation", "--env", "irsim", "--json"]
    result = invoke(*args, "--rooms", closet, "--episodes", "2")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout.strip().splitlines()[-1])["success"] == 0.0
    walled = with_wall("walled.yaml", "[[6.0, 2.9], [6.0, 4.1]]")
    result = invoke(*args, "--rooms", walled, "--episodes", "1")
    assert result.exit_code == 2 and "is blocked" in result.stderr, result.output
    doorless = tmp_path / "doorless.yaml"
    doorless.write_text(plan.split("\nexits:")[0] + "\n")
    result = invoke(*args, "--rooms", doorless, "--episodes", "1")
    assert result.exit_code == 2 and "no door" in result.stderr, result.output


def test_demos_make_and_show(tmp_path: Path) -> None:
    out = tmp_path / "demos"
    result = invoke("demos", "make", "--task", "navigation", "--count", "2", "--out", out)
    assert result.exit_code == 0, result.output
    result = invoke("demos", "show", out, "--rules")
    assert result.exit_code == 0, result.output
    # Two demonstrations, each read as the navigation's r-steps: in the room, then out.
    assert "demonstration 0:" in result.output and "demonstration 1:" in result.output
    assert "demonstration 2:" not in result.output
    steps = [line for line in result.output.splitlines() if " -> " in line]
    assert steps and all("place(" in line for line in steps)
    assert any("-> forward" in line for line in steps)
    assert any("-> turn(" in line for line in steps)


def test_experiment_paper_on_navigation(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    result = invoke(
        "experiment",
        "paper",
        "--task",
        "navigation",
        "--env",
        "practice",
        "--reps",
        "1",
        "--episodes",
        "2",
        "--snapshot-every",
        "1",
        "--snapshot-tasks",
        "2",
        "--demos",
        "1",
        "--test-episodes",
        "2",
        "--simulation-seconds",
        "1",
        "--practice-first",
        "20",
        "--workers",
        "1",
        "--conditions",
        "rl,hd-s-rl-fb",
        "--out",
        out,
    )
    assert result.exit_code == 0, result.output
    assert (out / "report.md").exists() and (out / "results.json").exists()
    # The practice before the first episode is recorded as the number used.
    identity = json.loads((out / "experiment.json").read_text())["identity"]
    assert identity["practice_first"] == 20.0
    # The report speaks of this task: its simulator and outcomes, and none of the paper's
    # pick-and-place figures beside ours.
    report = (out / "report.md").read_text()
    assert "practice simulator" in report and "outside the room, past a door" in report
    said = (out / "interventions.md").read_text()
    for pickplace in ("kinematic", "object is placed", "Paper RL", "*paper (full system)*", "88%"):
        assert pickplace not in report, pickplace
    assert "Paper RL" not in (out / "table2.md").read_text()
    assert "HD + S + RL + FB" in said  # the teacher's shares, without the paper's 60/40
    for pickplace in ("| *paper* |", "paper: about"):
        assert pickplace not in said and pickplace not in report, pickplace
    # Nor in results.json, where the Fetch study's Table 2 and 88% read as this task's baselines.
    results = json.loads((out / "results.json").read_text())
    assert "paper" not in results and not {"paper_rl", "paper_total"} & set(results["speedup"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["learn", "--task", "navigation", "--rooms", "castle", "--out", "x.json"], "castle"),
        (["learn", "--task", "pickplace", "--rooms", "plain", "--out", "x.json"], "--rooms"),
        (["learn", "--task", "navigation", "--env", "kinematic", "--out", "x.json"], "irsim"),
    ],
)
def test_bad_task_flags_are_one_line_errors(args: list[str], message: str) -> None:
    result = invoke(*args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
