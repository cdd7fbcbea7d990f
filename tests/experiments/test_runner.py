"""The runner: repetitions on disk as they finish, resume after a kill, refusal of other
settings, and the report's files holding the records' numbers."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter

import pytest
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.errors import UserError
from teachrl.experiments.metrics import on_robot_clock
from teachrl.experiments.paper import (
    PaperConfig,
    deterministic_part,
    repetition_seed,
    run_repetition,
)
from teachrl.experiments.records import RepetitionRecord
from teachrl.experiments.runner import jobs_of, repetition_path, run_experiment
from teachrl.experiments.summary import KINDS, convergence


def test_repetitions_are_independent_and_paired():
    seeds = [repetition_seed(3, r) for r in range(4)]
    assert len(set(seeds)) == 4
    assert seeds == [repetition_seed(3, r) for r in range(4)]
    assert repetition_seed(4, 0) != seeds[0]


def test_a_repetition_records_every_episode_and_its_test(tiny):
    record = run_repetition(tiny, "hd-s-rl-fb", 1)
    assert len(record.episodes) == tiny.episodes
    assert all(e.robot_time > e.waiting_time >= 0 for e in record.episodes)
    assert record.seed == repetition_seed(tiny.seed, 1)
    assert record.test.episodes == tiny.test_episodes
    assert record.demonstrations == tiny.demos and record.demo_time > 0
    assert record.simulation_time >= tiny.simulation_seconds * tiny.episodes
    # The practice before the first episode is kept apart, so that convergence before any real
    # episode still counts it (below), and is part of the totals.
    assert record.first_practice_time >= tiny.practice_first and record.first_practice_wall > 0
    assert record.simulation_time >= record.first_practice_time + tiny.simulation_seconds * (
        tiny.episodes
    )
    at_start = convergence(
        dataclasses.replace(
            record, snapshots=[dataclasses.replace(s, success=1.0) for s in record.snapshots]
        ),
        tiny.window,
        tiny.threshold,
    )
    # Converged before its first episode, it cost the robot its demonstrations alone.
    demonstrations = on_robot_clock(record.demo_time)
    assert at_start["episode"] == 0 and at_start["robot_time"] == demonstrations > 0
    assert at_start["simulation_time"] == record.first_practice_time
    assert at_start["total_time"] == demonstrations + record.first_practice_wall
    # A snapshot before the first episode and every `snapshot_every` after, on the clock.
    assert [s.episode for s in record.snapshots] == list(range(0, tiny.episodes + 1, 2))
    assert record.snapshots[-1].robot_time == pytest.approx(
        sum(e.robot_time for e in record.episodes)
    )
    # The simulated teacher spoke in a feedback condition, and it is counted by kind.
    said = Counter()
    for e in record.episodes:
        said.update(e.interventions)
    assert set(said) <= set(KINDS) | {"refused"} and said["command"] + said["qualifier"] > 0
    # What goes to disk reads back the same.
    assert RepetitionRecord.from_dict(json.loads(json.dumps(record.to_dict()))) == record
    # Same config, same record (but for the wall clock).
    assert deterministic_part(run_repetition(tiny, "hd-s-rl-fb", 1)) == deterministic_part(record)


def test_the_experiment_writes_every_repetition_and_the_report(tiny):
    seen = []
    result = run_experiment(tiny, on_repetition=lambda r, done, total: seen.append((done, total)))
    n = len(tiny.conditions) * tiny.reps
    assert result.ran == n and seen[-1] == (n, n)
    for condition, rep in jobs_of(tiny):
        assert repetition_path(tiny.out, condition, rep).is_file()
        assert (tiny.out / "policies" / f"{condition}-{rep:02d}.json").is_file()
    for name in ("figure5.png", "table2.md", "tests.md", "interventions.md", "report.md"):
        assert (tiny.out / name).stat().st_size > 0
    assert (tiny.out / "figure5.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    results = json.loads((tiny.out / "results.json").read_text())
    assert set(results["conditions"]) == set(tiny.conditions)
    for condition in tiny.conditions:
        c = results["conditions"][condition]
        records = [json.loads(repetition_path(tiny.out, condition, r).read_text()) for r in (0, 1)]
        # The summary's numbers are the records' numbers.
        assert c["test"]["success"] == pytest.approx(sum(r["test"]["success"] for r in records) / 2)
        per_rep = c["per_repetition"]
        assert c["total_robot_time_s"] == pytest.approx(sum(p["robot_time"] for p in per_rep) / 2)
        for p, r in zip(per_rep, records, strict=True):
            upto = p["episode"]
            assert p["robot_time"] == pytest.approx(
                on_robot_clock(r["demo_time"]) + sum(e["robot_time"] for e in r["episodes"][:upto])
            )
        assert c["episodes_to_converge"] == pytest.approx(sum(p["episode"] for p in per_rep) / 2)
        assert {"success", "incomplete", "failed"} <= set(c["test"])
        assert c["test"]["success"] + c["test"]["incomplete"] + c["test"]["failed"] == (
            pytest.approx(1.0)
        )
    table2 = (tiny.out / "table2.md").read_text()
    for condition in tiny.conditions:
        c = results["conditions"][condition]
        row = next(line for line in table2.splitlines() if line.startswith(f"| {c['label']} |"))
        assert f"{c['episodes_robot_time_s']:,.1f}" in row and f"{c['demo_time_s']:.1f}" in row
        assert "16,169" in row or condition != "rl"
    report = (tiny.out / "report.md").read_text()
    assert "figure5.png" in report and "16,169" in report and "88%" in report
    # The tests' and interventions' tables hold the records' numbers, column by column.
    tests_md, said_md = ((tiny.out / n).read_text() for n in ("tests.md", "interventions.md"))
    for condition in tiny.conditions:
        records = [json.loads(repetition_path(tiny.out, condition, r).read_text()) for r in (0, 1)]
        label = results["conditions"][condition]["label"]
        cells = _row(tests_md, label)
        outcomes = [sum(r["test"][k] for r in records) / 2 for k in ("success", "incomplete")]
        assert cells[1:3] == [f"{v:.1%}" for v in outcomes]
        counts = Counter()
        for r in records:
            for e in r["episodes"]:
                counts.update(e["interventions"])
        if condition != "hd-s-rl-fb":
            assert not any(counts.values()) and f"| {label} |" not in said_md
            continue
        cells = _row(said_md, label)
        said = counts["command"] + counts["qualifier"]
        assert said > 0 and cells[:2] == [str(counts["command"]), str(counts["qualifier"])]
        assert cells[5:7] == [
            f"{counts['command'] / said:.0%}",
            f"{counts['qualifier'] / said:.0%}",
        ]
    assert results["speedup"]["robot_time"] == pytest.approx(
        results["conditions"]["rl"]["total_robot_time_s"]
        / results["conditions"]["hd-s-rl-fb"]["total_robot_time_s"]
    )

    # Started again, it runs nothing and reports the same numbers.
    again = run_experiment(tiny)
    assert again.ran == 0
    assert again.results["conditions"] == results["conditions"]
    # The wall time reported is the experiment's, not the resumption's.
    assert again.results["wall_time_s"] == results["wall_time_s"] > 0


def _row(table: str, label: str) -> list[str]:
    """The cells after the label of a Markdown table's row for ``label``."""
    line = next(line for line in table.splitlines() if line.startswith(f"| {label} |"))
    return [c.strip() for c in line.strip("|").split("|")][1:]


def test_resuming_with_other_settings_is_refused_naming_the_difference(tiny, make_config):
    run_experiment(tiny, report=False)
    other = make_config(tiny.out, episodes=7)
    with pytest.raises(UserError, match="episodes=6"):
        run_experiment(other)
    with pytest.raises(UserError, match="teacher_options"):
        run_experiment(make_config(tiny.out, teacher_options={"max_answer": 4}))
    # Where and how it runs, and how many repetitions, may change.
    more = run_experiment(make_config(tiny.out, reps=3, workers=1), report=False)
    assert more.ran == len(tiny.conditions)
    # The same settings said otherwise are the same: conditions in another order (they run in
    # the paper's), a teacher option spelt otherwise, or a default given explicitly.
    from teachrl.teachers.simulated import SimulatedTeacherConfig

    default = SimulatedTeacherConfig().max_answer
    for same in (
        {"conditions": tuple(reversed(tiny.conditions))},
        {"teacher_options": {"max-answer": str(default)}},
        {"teacher_options": {"max_answer": default}},
    ):
        assert run_experiment(make_config(tiny.out, reps=3, **same), report=False).ran == 0


def test_a_record_of_another_experiment_is_refused(tiny):
    """Repetition files copied in from elsewhere, or edited, must be this experiment's."""
    run_experiment(tiny, report=False)
    first, second = (repetition_path(tiny.out, "rl", r) for r in (0, 1))
    kept = second.read_text()
    second.write_text(first.read_text())  # repetition 0's record as repetition 1's
    with pytest.raises(UserError, match=r"rl-01.json is a repetition with rep 0, not 1"):
        run_experiment(tiny, report=False)
    record = json.loads(kept)
    record["condition"] = "hd-s-rl"
    second.write_text(json.dumps(record))
    with pytest.raises(UserError, match="condition 'hd-s-rl', not 'rl'"):
        run_experiment(tiny, report=False)
    record = json.loads(kept)
    record["episodes"] = record["episodes"] * 2
    second.write_text(json.dumps(record))
    with pytest.raises(UserError, match="episodes 12, not 6"):
        run_experiment(tiny, report=False)
    second.write_text(kept)
    assert run_experiment(tiny, report=False).ran == 0


def test_a_report_of_fewer_repetitions_than_finished_is_refused(tiny, make_config):
    run_experiment(tiny, report=False)
    with pytest.raises(UserError, match="holds 2 repetitions: give --reps 2 or more"):
        run_experiment(make_config(tiny.out, reps=1))


def test_an_interrupted_invocation_keeps_its_wall_time(tiny, monkeypatch):
    """A run stopped after some repetitions records how long it ran, so the report of the
    resumed experiment counts its time too."""
    from teachrl.experiments import runner

    real = runner.get_backend("local")

    def one_then_ctrl_c(config, jobs):
        yield from real(config, jobs[:1])
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "get_backend", lambda name: one_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        run_experiment(tiny)
    sessions = json.loads((tiny.out / "experiment.json").read_text())["sessions"]
    assert [s["ran"] for s in sessions] == [1] and sessions[0]["wall_s"] > 0
    from teachrl.cli.experiment import kept_repetitions  # what its interrupted line says

    assert kept_repetitions(tiny).startswith(f"1 finished repetition is kept in {tiny.out}")


def _wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_a_killed_experiment_resumes_without_redoing_or_losing_repetitions(tmp_path, make_config):
    out = tmp_path / "exp"
    # One worker, slow enough repetitions that the kill lands mid-experiment.
    config = make_config(out, reps=4, episodes=15, workers=2)
    args = [
        "experiment", "paper", "--env", "kinematic", "--reps", "4", "--seed", "7",
        "--out", str(out), "--episodes", "15", "--snapshot-every", "2", "--snapshot-tasks", "3",
        "--demos", "2",
        "--conditions", "rl,hd-s-rl,hd-s-rl-fb", "--simulation-seconds", "2",
        "--practice-first", "2",
        "--test-episodes", "5", "--workers", "1",
    ]  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-c", "from teachrl.cli import main; main()", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    reps = out / "reps"
    try:
        landed = _wait_for(lambda: reps.is_dir() and len(list(reps.glob("*.json"))) >= 2, 60)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert landed
    before = {p.name: p.read_bytes() for p in reps.glob("*.json")}
    total = len(jobs_of(config))
    assert 2 <= len(before) < total, "the kill came after the experiment finished"
    assert not (out / "results.json").exists()

    resumed = run_experiment(config)
    assert resumed.ran == total - len(before)
    after = {p.name: p.read_bytes() for p in reps.glob("*.json")}
    assert len(after) == total
    for name, content in before.items():
        assert after[name] == content  # finished repetitions were not redone
    assert all(r.rep < 4 for r in resumed.records) and len(resumed.records) == total


def test_the_cli_runs_a_tiny_experiment_and_reports_user_errors_in_one_line(tmp_path):
    runner = CliRunner()
    out = tmp_path / "cli"
    base = ["experiment", "paper", "--env", "kinematic", "--out", str(out), "--reps", "1",
            "--episodes", "3", "--snapshot-every", "1", "--snapshot-tasks", "2", "--demos", "1",
            "--test-episodes", "2",
            "--conditions", "rl,hd-rl", "--workers", "1"]  # fmt: skip
    result = runner.invoke(app, base)
    assert result.exit_code == 0, result.output
    assert "report in" in result.output and (out / "results.json").is_file()
    for bad in (["--reps", "0"], ["--backend", "nowhere"], ["--conditions", "rl,magic"]):
        result = runner.invoke(app, [*base, *bad])
        assert result.exit_code == 2, result.output
        assert result.output.count("\n") == 1 and "error:" in result.output
    result = runner.invoke(app, [*base[:-2], "--workers", "1", "--demos", "3"])
    assert result.exit_code == 2 and "demos=1" in result.output


def test_run_main_runs_a_given_experiment_and_says_where_the_report_is(
    tmp_path, capsys, make_config
):
    from rich.console import Console

    from teachrl.cli.experiment import run_main

    config: PaperConfig = make_config(tmp_path / "main", reps=1, workers=1)
    console = Console(file=None, width=200)
    results = run_main(console, config)
    assert set(results["conditions"]) == set(config.conditions)
    printed = capsys.readouterr().out
    assert f"report: {config.out / 'report.md'}" in printed
    on_disk = json.loads((config.out / "results.json").read_text())
    # The table printed is the one on disk: each condition's robot time and test success.
    for c in on_disk["conditions"].values():
        # The label's own cell: "HD + S + RL" also begins the row of "HD + S + RL + FB".
        cell = re.compile(rf"^\W*{re.escape(c['label'])}(\s{{2,}}|\s*[│┃|])")
        (row,) = [line for line in printed.splitlines() if cell.match(line)]
        bound = "≥ " if c["lower_bound"] else ""
        assert f"{bound}{c['total_robot_time_s']:,.1f}" in row
        assert f"{c['test']['success']:.1%}" in row


def test_an_experiment_from_before_the_first_practice_resumes_only_without_it(tiny) -> None:
    """An ``experiment.json`` without ``practice_first`` had none: resuming it with the task's
    own budget is refused, naming the setting; with none it is accepted."""
    from teachrl.experiments.runner import EXPERIMENT_FILE, prepare

    prepare(tiny)
    path = tiny.out / EXPERIMENT_FILE
    document = json.loads(path.read_text())
    del document["identity"]["practice_first"]
    path.write_text(json.dumps(document))
    with pytest.raises(UserError, match=r"practice_first=0\.0"):
        prepare(dataclasses.replace(tiny, practice_first=None))
    prepare(dataclasses.replace(tiny, practice_first=0.0))


def test_a_process_names_the_code_it_imported_however_the_checkout_moves(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Commits landing in the checkout during a long run do not change the code a running
    process loaded, so its records name the commit of its first question, every time."""
    from teachrl.experiments import paper

    heads = iter(["a" * 40, "b" * 40])
    asked: list[list[str]] = []

    def git(args: list[str], **_: object) -> subprocess.CompletedProcess[str]:
        asked.append(args)
        return subprocess.CompletedProcess(args, 0, next(heads) if "rev-parse" in args else "", "")

    paper._first_code_version.cache_clear()
    monkeypatch.setattr(subprocess, "run", git)
    try:
        first = paper.code_version()
        first["commit"] = "edited"  # a caller's copy: the process's answer is not changed
        assert paper.code_version() == {"commit": "a" * 40, "dirty": False}
        assert sum("rev-parse" in args for args in asked) == 1
    finally:
        paper._first_code_version.cache_clear()  # the next test asks the real git


def test_an_experiment_given_its_directory_as_text_from_python_takes_it_as_a_path() -> None:
    from pathlib import Path

    from teachrl.experiments.paper import PaperConfig

    assert PaperConfig(out="runs/mine", env="kinematic").out == Path("runs/mine")  # type: ignore[arg-type]
