"""Tests of the ``teachrl`` command with tiny budgets: learn, evaluate, policy, demos, run."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.cli.validate import parse_options
from teachrl.errors import UserError
from teachrl.storage.datasets import load_demonstrations
from teachrl.storage.policies import load_policy
from teachrl.tasks import get_task

EXAMPLE = Path(str(resources.files("teachrl") / "data" / "example_mocap.csv"))
runner = CliRunner()


@pytest.fixture(autouse=True)
def user_dirs(tmp_path, monkeypatch):
    """Sessions are recorded by default in the user's data directory: keep it in tmp_path."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))


def invoke(*args: str | Path):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def policy(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("policy") / "policy.json"
    result = invoke(
        "learn", "--episodes", "3", "--demos", "2", "--seed", "1", "--out", out, "--no-record"
    )
    assert result.exit_code == 0, result.output
    return out


def test_learn_writes_a_policy_and_a_summary(policy):
    table, meta = load_policy(policy, get_task("pickplace"))
    assert len(table) > 0
    assert (meta["condition"], meta["episodes"], meta["seed"], meta["demonstrations"]) == (
        "hd-rl",
        3,
        1,
        2,
    )


def _summary(output: str) -> dict[str, str]:
    """``learn``'s summary table: each row's label and value."""
    rows = [line.split("│") for line in output.splitlines() if line.count("│") == 3]
    return {r[1].strip(): r[2].strip() for r in rows}


def test_learn_prints_the_summary(tmp_path):
    out = tmp_path / "p.json"
    result = invoke("learn", "--episodes", "4", "--demos", "2", "--out", out)
    assert result.exit_code == 0, result.output
    assert "policy saved to" in result.stdout
    # The summary's figures are the run's, as the saved policy records them.
    table, meta = load_policy(out, get_task("pickplace"))
    rows = _summary(result.stdout)
    assert rows["episodes on the robot"] == "4" and rows["r-states learned"] == str(len(table))
    assert "wall time" in rows  # not "(since the resume)": nothing ran before it
    assert rows["success, last 4"] == f"{meta['final_success']:.0%}"
    assert rows["robot time, episodes"] == f"{meta['robot_time']:.1f} s" and meta["robot_time"] > 0
    # The demonstrations on the same clock: their motion at the teaching speed.
    shown = float(rows["demonstrations"].split("(")[1].split(" s of robot time")[0])
    assert rows["demonstrations"].startswith("2 (") and shown > 0


def test_learn_counts_a_persons_demonstrations_for_the_time_they_held_the_robot(tmp_path):
    """Demonstrations recorded by keys keep the seconds the person took; ``learn`` counts those
    on the robot clock (the robot stood while they decided), and a resumed run keeps them."""
    import numpy as np

    from teachrl.storage.datasets import save_demonstrations
    from teachrl.tasks import make_env
    from teachrl.tasks.base import scripted_demonstrations

    task = get_task("pickplace")
    traces = scripted_demonstrations(task, make_env(task, "kinematic"), 2, np.random.default_rng(0))
    for trace in traces:
        trace.meta["person_time"] = 50.0
    save_demonstrations(tmp_path / "keys", traces, "pickplace", "kinematic")
    shown = invoke("demos", "show", tmp_path / "keys")
    assert "robot time" in shown.stdout and shown.stdout.count("50.00 s") == 2
    out = tmp_path / "p.json"
    result = invoke("learn", "--episodes", "2", "--demos-from", tmp_path / "keys", "--out", out)
    assert result.exit_code == 0, result.output
    assert _summary(result.stdout)["demonstrations"] == "2 (100.0 s of robot time)"


def test_learn_from_the_example_csv_with_options(tmp_path):
    out = tmp_path / "p.json"
    result = invoke(
        "learn",
        "--episodes",
        "2",
        "--demos-from",
        EXAMPLE,
        "--condition",
        "hd-s-rl",
        "--simulation-seconds",
        "0.5",
        "--practice-first",
        "0.5",
        "--blend",
        "--out",
        out,
    )
    assert result.exit_code == 0, result.output
    _, meta = load_policy(out, get_task("pickplace"))
    assert meta["demonstrations"] == 1 and meta["demos_from"].endswith("example_mocap.csv")
    assert "simulated practice" in result.stdout
    assert meta["blend"] is True and (meta["ask"], meta["command_margin"]) == ("unruled", 5.0)


def test_policy_show_prints_rules_best_first(policy):
    result = invoke("policy", "show", policy, "--top", "3")
    assert result.exit_code == 0, result.output
    rules = [line for line in result.stdout.splitlines() if line.startswith("If ")]
    assert len(rules) == 3
    assert all(" Then " in line and "(Q=" in line for line in rules)
    q = [float(line.split("(Q=")[1].split(")")[0]) for line in rules]
    assert q == sorted(q, reverse=True)


def test_evaluate_json_prints_exactly_one_object(policy):
    result = invoke("evaluate", "--policy", policy, "--episodes", "3", "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)  # fails if anything else is on stdout
    assert {"success", "incomplete", "failed", "mean_steps", "episodes"} <= set(data)
    assert data["episodes"] == 3
    assert data["success"] + data["incomplete"] + data["failed"] == pytest.approx(1.0)


def test_the_progress_lines_say_what_their_rate_is_over(policy, tmp_path):
    """evaluate's last line is the success of every episode so far (it was the last episode's
    outcome, which read as a count), and learn's is over the episodes there were, not "last 20"
    after 3."""
    result = invoke("evaluate", "--policy", policy, "--episodes", "3", "--json")
    assert result.exit_code == 0, result.output
    rate = json.loads(result.stdout)["success"]
    assert f"evaluating: 3/3 success {rate:.0%} so far" in result.stderr.splitlines()[-1]
    out = tmp_path / "p.json"
    result = invoke("learn", "--episodes", "3", "--demos", "1", "--out", out, "--no-record")
    assert result.exit_code == 0, result.output
    assert "learning (hd-rl): 3/3 success" in result.stderr
    assert "(last 3)" in result.stderr and "(last 20)" not in result.stderr


def test_evaluate_prints_a_table(policy):
    result = invoke("evaluate", "--policy", policy, "--episodes", "2", "--seed", "4")
    assert result.exit_code == 0, result.output
    for word in ("success", "incomplete", "failed", "mean steps", "at full speed"):
        assert word in result.stdout
    # The figures are those of the greedy policy on the same tasks, evaluated directly.
    from teachrl.session.evaluation import EvaluateConfig, evaluate

    task = get_task("pickplace")
    scores = evaluate(load_policy(policy, task)[0], task, EvaluateConfig(episodes=2, seed=4))
    row = [line for line in result.stdout.splitlines() if line.count("│") >= 6][-1].split("│")
    assert [c.strip() for c in row[1:6]] == [
        "2",
        f"{scores.success:.0%}",
        f"{scores.incomplete:.0%}",
        f"{scores.failed:.0%}",
        f"{scores.mean_steps:.1f}",
    ]


def test_demos_make_show_and_import(tmp_path):
    made = tmp_path / "made"
    result = invoke("demos", "make", "--count", "2", "--seed", "5", "--out", made)
    assert result.exit_code == 0, result.output
    assert len(load_demonstrations(made)) == 2

    result = invoke("demos", "show", made, "--rules")
    assert result.exit_code == 0, result.output
    assert "strategy" in result.stdout and "r-steps" in result.stdout
    assert "demonstration 1:" in result.stdout and " -> move(" in result.stdout

    imported = tmp_path / "imported"
    result = invoke("demos", "import", EXAMPLE, "--out", imported)
    assert result.exit_code == 0, result.output
    (trace,) = load_demonstrations(imported)
    assert trace.meta["source"] == "mocap"
    result = invoke("demos", "show", imported)
    assert result.exit_code == 0 and "human" in result.stdout


def test_parse_options():
    assert parse_options(["a=1", "b=x", "c=[1, 2]"]) == {"a": 1, "b": "x", "c": [1, 2]}
    with pytest.raises(UserError):
        parse_options(["novalue"])


def _bad_csv(tmp_path: Path) -> Path:
    path = tmp_path / "demo.csv"
    path.write_text(EXAMPLE.read_text().replace("0.2333,", "0.0100,", 1))
    return path


def _other_task_policy(tmp_path: Path, policy: Path) -> Path:
    doc = json.loads(policy.read_text())
    doc["task"] = "juggling"
    path = tmp_path / "nav.json"
    path.write_text(json.dumps(doc))
    return path


def _taskless_policy(tmp_path, policy):
    doc = json.loads(policy.read_text())
    del doc["task"]  # it said "a policy for task None"
    path = tmp_path / "notask.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["evaluate", "--policy", "{tmp}/missing.json"], "no such policy file"),
        (["policy", "show", "{tmp}/missing.json"], "no such policy file"),
        (["evaluate", "--policy", "{policy}", "--env", "moon"], "no environment 'moon'"),
        # -1 and 0 are refused in the same words where 0 episodes would do nothing
        (["evaluate", "--policy", "{policy}", "--episodes", "0"], "--episodes 0: the number of "),
        (["evaluate", "--policy", "{policy}", "--episodes", "-1"], "must be from 1 to"),
        (["teach", "--episodes", "0"], "--episodes 0: the number of episodes must be from 1 to"),
        (["teach", "--phrase-confidence", "0.7"], "--phrase-confidence is for --voice"),
        (["teach", "--voice", "--phrase-confidence", "2"], "a confidence must be from 0 to 1"),
        (["experiment", "paper", "--episodes", "0", "--out", "{tmp}/x"], "must be from 1 to"),
        (["evaluate", "--policy", "{nav}"], "a policy for task 'juggling'"),
        (["evaluate", "--policy", "{notask}"], 'corrupt policy file (no "task" names'),
        (["learn", "--out", "{tmp}/p.json", "--env", "moon"], "no environment 'moon'"),
        (["learn", "--out", "{tmp}/p.json", "--condition", "magic"], "unknown condition 'magic'"),
        (["learn", "--out", "{tmp}/p.json", "--episodes", "-1"], "must be from 0 to"),
        (["learn", "--out", "{tmp}/p.json", "--demos-from", "{tmp}/none.csv"], "no such file"),
        (["learn", "--out", "{tmp}/p.json", "--demos-from", "{bad}"], "demo.csv line 12: time"),
        (["learn", "--out", "{tmp}/p.json", "--teacher-option", "oops"], "not key=value"),
        (["learn", "--out", "{tmp}/p.json", "--ask", "often"], "--ask must be one of unseen,"),
        (["experiment", "paper", "--loop-escape", "-1", "--out", "{tmp}/x"], "--loop-escape must"),
        (["demos", "show", "{bad}"], "demo.csv line 12: time goes backwards (0.01 after 0.20)"),
        (["demos", "import", "{bad}", "--out", "{tmp}/d"], "demo.csv line 12"),
        (["demos", "make", "--count", "0", "--out", "{tmp}/d"], "--count 0: the number"),
        (["demos", "make", "--out", "{policy}"], "exists and is not a directory"),
        (["policy", "show", "{policy}", "--top", "0"], "--top 0: the number of rules"),
        (["policy", "show", "{bad}"], "corrupt policy file"),
    ],
)
def test_user_errors_exit_2_with_one_line(tmp_path, policy, args, message):
    values = {
        "tmp": tmp_path,
        "policy": policy,
        "bad": _bad_csv(tmp_path),
        "nav": _other_task_policy(tmp_path, policy),
        "notask": _taskless_policy(tmp_path, policy),
    }
    result = invoke(*(a.format(**values) for a in args))
    assert result.exit_code == 2, result.output
    assert not isinstance(result.exception, Exception) or isinstance(
        result.exception, SystemExit
    ), result.exception
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ") and message in lines[0], lines[0]
    assert "Traceback" not in result.output
    assert result.stdout == ""


def test_demonstrations_that_cannot_be_are_refused_before_a_session_is_recorded(tmp_path, policy):
    """A missing path or a policy given as demonstrations left a 'failed' session behind."""
    from teachrl.storage.sessions import list_sessions

    store = tmp_path / "s.sqlite"
    for given, message in ((tmp_path / "none", "no such file"), (policy, "is a JSON file")):
        result = invoke(
            "learn", "--out", tmp_path / "p.json", "--demos-from", given, "--store", store
        )
        assert result.exit_code == 2 and message in result.stderr, result.output
        assert not store.exists() or list_sessions(store) == []


@pytest.mark.parametrize(
    "meta", [{"condition": "teach"}, {"condition": "hd-rl-fb", "taught_from": "teachrl console"}]
)
def test_learn_does_not_write_over_a_policy_a_person_taught(tmp_path, policy, meta):
    """It replaced one silently, where teach and the console refuse to write over anything."""
    doc = json.loads(policy.read_text())
    doc["meta"].update(meta, episodes=12)
    taught = tmp_path / "taught.json"
    taught.write_text(json.dumps(doc))
    kept = taught.read_bytes()
    result = invoke("learn", "--episodes", "1", "--demos", "1", "--out", taught, "--no-record")
    assert result.exit_code == 2 and "holds a policy a person taught (12" in result.stderr
    assert taught.read_bytes() == kept
    learned = tmp_path / "learned.json"
    learned.write_bytes(policy.read_bytes())
    again = invoke("learn", "--episodes", "1", "--demos", "1", "--out", learned, "--no-record")
    assert again.exit_code == 0, again.output  # a learned one is made again by its command


def test_sessions_are_recorded_by_default_to_store_or_not_at_all(tmp_path):
    args = ["learn", "--episodes", "1", "--demos", "1", "--out", tmp_path / "p.json"]
    store = tmp_path / "sessions.sqlite"
    default = tmp_path / "xdg" / "teachrl" / "sessions.sqlite"  # the user's store, here
    result = invoke(*args, "--store", store)
    assert result.exit_code == 0, result.output
    assert store.exists() and not default.exists()
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    assert default.exists()
    result = invoke(*args, "--store", tmp_path / "other.sqlite", "--no-record")
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "other.sqlite").exists()


def test_a_learn_session_records_the_answers_to_the_robots_questions(tmp_path):
    """The simulated teacher's answers, which the robot waited for, are in the record as
    events marked ``answer`` (as teach's and the console's are), not only counted."""
    import sqlite3

    store = tmp_path / "s.sqlite"
    args = ["learn", "--condition", "rl-fb", "--episodes", "3", "--out", tmp_path / "p.json"]
    result = invoke(*args, "--store", store)
    assert result.exit_code == 0, result.output
    conn = sqlite3.connect(store)
    try:
        asked = sum(
            json.loads(i).get("asked", 0)
            for (i,) in conn.execute("SELECT interventions FROM episodes")
        )
        extras = [json.loads(e or "{}") for (e,) in conn.execute("SELECT extra FROM events")]
        kinds = [k for (k,) in conn.execute("SELECT kind FROM events WHERE extra LIKE '%answer%'")]
        (meta,) = conn.execute("SELECT meta FROM sessions").fetchone()
    finally:
        conn.close()
    answers = [e for e in extras if e.get("answer")]
    assert 0 < len(answers) <= asked
    assert set(kinds) == {"command"}
    # The settings recorded are the loop's as it ran: at the teaching speed, not the default 1.
    assert json.loads(meta)["loop"]["speed"] == json.loads(meta)["teaching_speed"] == 0.25


def test_evaluate_records_a_video(tmp_path, policy):
    video = tmp_path / "eval.gif"
    result = invoke("evaluate", "--policy", policy, "--episodes", "1", "--video", video)
    assert result.exit_code == 0, result.output
    assert video.stat().st_size > 1000
    assert video.read_bytes()[:3] == b"GIF"


def test_resume_refuses_other_teacher_settings(tmp_path):
    """A checkpoint keeps how its run's teacher and practice behave; --resume with others is
    refused, as with another condition or seed."""
    import dataclasses

    from teachrl.cli.learning import Checkpoints, resume_point
    from teachrl.core.rq import RQLearner
    from teachrl.session.training import LearnConfig

    out = tmp_path / "p.json"
    config = LearnConfig(condition="hd-rl-fb", episodes=10, teacher_options={"misrecognition": 0.3})
    from teachrl.core.relational import RState

    learner = RQLearner(config.rq)
    learner.table.add_state(RState(()))  # a checkpoint holds what its episodes met
    checkpoints = Checkpoints(out, config, learner, 2, 0)
    checkpoints.done = 4
    checkpoints.save()
    assert resume_point(out, config)[1] == 4
    for other in (
        {"teacher_options": {}},
        {"teacher_options": {"misrecognition": 0.4}},
        {"simulation_seconds": 1.0},
    ):
        with pytest.raises(UserError, match="resume with the same options"):
            resume_point(out, dataclasses.replace(config, **other))
    with pytest.raises(UserError, match=r"misrecognition=0\.3, not misrecognition=0\.2"):
        resume_point(out, dataclasses.replace(config, teacher_options={}))
    # The same run, said otherwise: the default teacher named, a default option given.
    for same in (
        {"teacher": "simulated"},
        {"teacher_options": {"misrecognition": "0.3", "rate": 2.0}},
    ):
        assert resume_point(out, dataclasses.replace(config, **same))[1] == 4


def _checkpoint(out: Path, done: int, episodes: int = 10):
    """A checkpoint of a learn run of ``episodes`` with ``done`` of them done, and its config."""
    from teachrl.cli.learning import Checkpoints
    from teachrl.core.relational import RState
    from teachrl.core.rq import RQLearner
    from teachrl.session.training import LearnConfig

    config = LearnConfig(episodes=episodes)
    learner = RQLearner(config.rq)
    learner.table.add_state(RState(()))  # a checkpoint holds what its episodes met
    checkpoints = Checkpoints(out, config, learner, 2, 0)
    checkpoints.done = done
    checkpoints.save()
    return config


def test_resume_refuses_a_checkpoint_with_every_episode_done(tmp_path):
    """Nothing is left to learn: resuming would run no episode and mark the policy finished."""
    from teachrl.cli.learning import resume_point

    out = tmp_path / "p.json"
    config = _checkpoint(out, done=4, episodes=4)
    with pytest.raises(UserError, match="already has 4 of --episodes 4"):
        resume_point(out, config)


@pytest.mark.parametrize("key", ["condition", "env", "seed"])
def test_resume_refuses_a_checkpoint_that_does_not_say_a_setting_it_must(tmp_path, key):
    """A hand-edited checkpoint without its seed (condition, env) is one line, not KeyError."""
    from teachrl.cli.learning import resume_point

    out = tmp_path / "p.json"
    config = _checkpoint(out, done=2)
    doc = json.loads(out.read_text())
    del doc["meta"][key]
    out.write_text(json.dumps(doc))
    with pytest.raises(UserError, match=f"does not say what --{key} it was learned with"):
        resume_point(out, config)


@pytest.mark.parametrize("done", [-1, 2.5, True, None])
def test_resume_refuses_a_checkpoint_with_no_valid_episodes_done(tmp_path, done):
    from teachrl.cli.learning import resume_point

    out = tmp_path / "p.json"
    config = _checkpoint(out, done=4)
    doc = json.loads(out.read_text())
    doc["meta"]["episodes_done"] = done
    out.write_text(json.dumps(doc))
    with pytest.raises(UserError, match="has no valid episodes_done"):
        resume_point(out, config)


def test_checkpoints_save_once_every_period(tmp_path, monkeypatch):
    """With ``--checkpoint-every 2`` the policy is written after episodes 2, 4 and 6, not after
    every episode once the first period is reached, nor a period late."""
    from teachrl.cli import learning
    from teachrl.core.rq import RQLearner
    from teachrl.session.training import LearnConfig

    saved: list[int] = []
    monkeypatch.setattr(
        learning, "save_policy", lambda path, table, task, meta: saved.append(meta["episodes_done"])
    )
    config = LearnConfig(episodes=10)
    checkpoints = learning.Checkpoints(tmp_path / "p.json", config, RQLearner(config.rq), 2, 0)
    for _ in range(7):
        checkpoints.after_episode(None)  # type: ignore[arg-type]
    assert saved == [2, 4, 6]


def test_run_totals_add_what_an_invocation_did_to_what_ran_before():
    """A resumed run's totals: every count and time of the episodes before the interrupt plus
    this invocation's, and the successes of the last SUCCESS_WINDOW episodes only."""
    from types import SimpleNamespace

    from teachrl.cli.learning import SUCCESS_WINDOW, RunTotals

    before = RunTotals(2, 1.5, 6.0, SUCCESS_WINDOW, 40.0, [True] * SUCCESS_WINDOW, 3, 9.0)
    episodes = [SimpleNamespace(robot_time=2.5, success=False)]
    result = SimpleNamespace(
        demonstrations=[],
        demo_time=0.0,
        episodes=episodes,
        simulation_episodes=1,
        simulation_time=0.5,
    )
    totals = before.plus(result)  # type: ignore[arg-type]
    assert totals == RunTotals(
        2, 1.5, 6.0, SUCCESS_WINDOW + 1, 42.5, [True] * (SUCCESS_WINDOW - 1) + [False], 4, 9.5
    )


def _interrupted_learn(monkeypatch, args, after: int) -> None:
    """Run ``learn`` with ``args`` and stop it by Ctrl-C after ``after`` episodes; the
    checkpoints then save as before, for the resume."""
    from teachrl.cli import learning

    first = learning.Checkpoints.after_episode

    def stopped(self, report):
        first(self, report)
        if self.done == after:
            raise KeyboardInterrupt

    with monkeypatch.context() as patched:
        patched.setattr(learning.Checkpoints, "after_episode", stopped)
        assert invoke(*args).exit_code == 130


def test_a_resumed_learn_reports_and_records_the_whole_run(tmp_path, monkeypatch):
    """A run stopped after 3 of 5 episodes and resumed: its summary and policy count all five
    episodes, their robot time and the demonstrations that seeded it, not the last two alone."""
    out = tmp_path / "p.json"
    args = ["learn", "--episodes", "5", "--demos", "2", "--out", out, "--no-record"]
    args += ["--checkpoint-every", "1"]
    _interrupted_learn(monkeypatch, args, after=3)
    so_far = json.loads(out.read_text())["meta"]["so_far"]
    assert (so_far["episodes"], so_far["demonstrations"], len(so_far["recent"])) == (3, 2, 3)
    assert so_far["robot_time"] > 0
    # A checkpoint says what it is, where a finished policy gives its figures.
    shown = invoke("policy", "show", out, "--top", "1")
    assert "an interrupted learn run (3 of 5 episodes): teachrl learn --resume" in shown.stdout
    tested = invoke("evaluate", "--policy", out, "--episodes", "2")
    assert tested.exit_code == 0 and "holds an interrupted learn run (3 of 5" in tested.stderr
    result = invoke(*args, "--resume")
    assert result.exit_code == 0, result.output
    lines = {line.split("│")[1].strip(): line for line in result.output.splitlines() if "│" in line}
    assert lines["episodes on the robot"].split("│")[2].strip() == "5"
    assert lines["demonstrations"].split("│")[2].strip().startswith("2 ")
    assert "success, last 5" in lines
    assert "wall time (since the resume)" in lines
    meta = json.loads(out.read_text())["meta"]
    assert meta["demonstrations"] == 2 and meta["complete"] is True
    assert meta["robot_time"] > so_far["robot_time"]


def test_an_older_checkpoints_totals_put_its_demonstrations_on_the_robot_clock():
    """A checkpoint from before ``demo_robot_time`` was kept resumes with its demonstrations'
    motion at the teaching speed, not with no demonstrations or with every total lost."""
    from teachrl.cli.learning import RunTotals

    old = {"demonstrations": 2, "demo_time": 1.5, "episodes": 3, "robot_time": 9.0}
    old |= {"recent": [True, False, True], "simulation_episodes": 0, "simulation_time": 0.0}
    totals = RunTotals.from_meta({"so_far": old})
    assert (totals.episodes, totals.demo_robot_time) == (3, 6.0)


def test_a_checkpoint_from_before_the_learning_loop_resumes_only_with_the_papers(
    tmp_path, monkeypatch
):
    """A checkpoint that names no loop was learned with the paper's (ask in every unseen
    r-state, no command margin): resuming it with today's defaults would change the loop in
    the middle of the run."""
    out = tmp_path / "p.json"
    args = ["learn", "--episodes", "3", "--demos", "1", "--out", out, "--no-record"]
    _interrupted_learn(monkeypatch, [*args, "--checkpoint-every", "1"], after=1)
    doc = json.loads(out.read_text())
    for key in ("ask", "command_margin"):  # as an older teachrl wrote it
        del doc["meta"][key]
    out.write_text(json.dumps(doc))
    refused = invoke(*args, "--resume")
    assert refused.exit_code == 2 and "--ask unseen, not unruled" in refused.output
    resumed = invoke(*args, "--resume", "--ask", "unseen", "--command-margin", "0")
    assert resumed.exit_code == 0, resumed.output


def test_the_default_experiment_directory_resumes_across_midnight(tmp_path, monkeypatch):
    """``runs/<prefix>-<date>``, or when today has none yesterday's left unfinished."""
    import datetime as dt

    from teachrl.cli.experiment import default_out

    monkeypatch.chdir(tmp_path)
    day = dt.date.today()
    today = Path("runs") / f"run-{day.isoformat()}"
    assert default_out("run") == today
    yesterday = Path("runs") / f"run-{(day - dt.timedelta(days=1)).isoformat()}"
    older = Path("runs") / "run-2000-01-01"
    for directory in (older, yesterday):
        directory.mkdir(parents=True)
        (directory / "experiment.json").write_text("{}")
    assert default_out("run") == yesterday  # stopped before midnight: the same command resumes
    (yesterday / "results.json").write_text("{}")
    assert default_out("run") == today  # finished; and an abandoned older one is not taken
    (yesterday / "results.json").unlink()
    today.mkdir()
    assert default_out("run") == today


def test_a_learn_stopped_in_its_practice_counts_only_the_episodes_done(tmp_path, monkeypatch):
    """Ctrl-C in the practice after episode 3: the checkpoint holds 2 episodes done, and its
    totals count those 2, not the third whose practice was cut (a review's case)."""
    from teachrl.session import training

    out = tmp_path / "p.json"
    args = ["learn", "--condition", "hd-s-rl", "--episodes", "5", "--demos", "1", "--out", out]
    args += ["--no-record", "--checkpoint-every", "1", "--simulation-seconds", "1"]
    args += ["--practice-first", "0"]
    real, calls = training.practice, []

    def practice(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(training, "practice", practice)
    assert invoke(*args).exit_code == 130
    meta = json.loads(out.read_text())["meta"]
    assert meta["episodes_done"] == meta["so_far"]["episodes"] == 2
    monkeypatch.setattr(training, "practice", real)
    result = invoke(*args, "--resume")
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["meta"]["episodes"] == 5
    rows = [line for line in result.output.splitlines() if "episodes on the robot" in line]
    assert rows and rows[0].split("│")[2].strip() == "5", result.output
