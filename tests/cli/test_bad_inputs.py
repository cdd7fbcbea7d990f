"""The bad-input suite: every class of mistake a user can make ends in one ``error:`` line.

Each case runs the real entry point (:func:`teachrl.cli.main`, what the ``teachrl`` script
calls) on a broken value, file, path or stdin, and asserts exit code 2, exactly one line on
stderr starting with ``error:``, no traceback, and that every file that existed before the
command (policies, datasets, session records, experiment directories) is byte for byte the
same after it. The classes are those of issue 17; ``benchmarks/probe_bad_inputs.py`` probes
the same classes with other examples.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sqlite3
import subprocess
import sys
from collections.abc import Callable, Iterator
from importlib import resources
from pathlib import Path

import h5py
import numpy as np
import pytest
from checks import assert_one_line_error

from teachrl.cli import main
from teachrl.storage.datasets import save_demonstrations
from teachrl.tasks import get_task, make_env

EXAMPLE = Path(str(resources.files("teachrl") / "data" / "example_mocap.csv"))


@pytest.fixture(autouse=True)
def user_dirs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The default session store lives in tmp_path, and stdin is not a terminal."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("COLUMNS", "200")


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Good files to break: a policy, a dataset, a session store."""
    root = tmp_path_factory.mktemp("world")
    policy = root / "policy.json"
    with pytest.raises(SystemExit) as done:
        main(["learn", "--episodes", "2", "--demos", "1", "--out", str(policy), "--no-record"])
    assert done.value.code == 0
    from teachrl.tasks.pickplace.expert import demonstrate

    env = make_env(get_task("pickplace"), "kinematic")
    traces = demonstrate(env, 2, np.random.default_rng(3))
    env.close()
    dataset = save_demonstrations(root / "dataset", traces, "pickplace")
    store = root / "sessions.sqlite"
    with pytest.raises(SystemExit) as done:
        main(
            [
                "learn",
                "--episodes",
                "1",
                "--demos",
                "1",
                "--out",
                str(root / "p2.json"),
                "--store",
                str(store),
            ]
        )
    assert done.value.code == 0
    assert stored_sessions(store) == 1  # the cases below break a store that holds a session
    return {"root": root, "policy": policy, "dataset": dataset, "store": store}


def stored_sessions(store: Path) -> int:
    """The sessions in ``store``, read only (a missing file is an error, not an empty database),
    after SQLite's own integrity check."""
    conn = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    try:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        return int(conn.execute("SELECT COUNT(*) FROM sessions").fetchone()[0])
    finally:
        conn.close()


def snapshot(*roots: Path) -> dict[str, str]:
    """Every file under ``roots`` with the hash of its bytes."""
    files = {}
    for root in roots:
        for path in sorted(root.rglob("*")):
            # SQLite's side files and an experiment's (empty) lock file come and go.
            if path.is_file() and not path.name.endswith(("-wal", "-shm", ".lock")):
                files[str(path)] = hashlib.sha256(path.read_bytes()).hexdigest()
    return files


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Run ``teachrl ARGS`` in this process; its exit code and stderr."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    code = exit_info.value.code
    return (code if isinstance(code, int) else 1), capsys.readouterr().err


# -- how to break each kind of file ---------------------------------------------------------


def edited_policy(world: dict[str, Path], tmp: Path, change: Callable[[dict], None]) -> Path:
    doc = json.loads(world["policy"].read_text())
    change(doc)
    path = tmp / "edited.json"
    path.write_text(json.dumps(doc))
    return path


def checkpoint(world: dict[str, Path], tmp: Path) -> Path:
    """The policy as an interrupted ``learn`` leaves it: 3 of 10 episodes done."""
    return edited_policy(
        world, tmp, lambda d: d["meta"].update(complete=False, episodes_done=3, episodes=10)
    )


def first_action(doc: dict) -> dict:
    return next(a for s in doc["table"]["states"] for a in s["actions"])


def copied_dataset(world: dict[str, Path], tmp: Path) -> Path:
    import shutil

    path = tmp / "copy"
    shutil.copytree(world["dataset"], path)
    return path


def edit_metadata(path: Path, change: Callable[[dict], object]) -> Path:
    meta_path = path / "data" / "metadata.json"
    meta = json.loads(meta_path.read_text())
    new = change(meta)
    meta_path.write_text(json.dumps(meta if new is None else new))
    return path


def edit_episode(path: Path, change: Callable[[h5py.Group], None]) -> Path:
    with h5py.File(path / "data" / "main_data.hdf5", "r+") as f:
        change(f["episode_0"])
    return path


def replace_dataset(group: h5py.Group, name: str, values: np.ndarray) -> None:
    del group[name]
    group.create_dataset(name, data=values)


def flip_bytes(path: Path) -> Path:
    data_file = path / "data" / "main_data.hdf5"
    data = bytearray(data_file.read_bytes())
    for i in range(0, len(data), 97):
        data[i] ^= 0xFF
    data_file.write_bytes(bytes(data))
    return path


def vocabulary(tmp: Path, text: str | bytes) -> Path:
    path = tmp / "vocab.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def learn_with_teacher(name: str) -> Callable[[dict[str, Path], Path], list[str]]:
    """``learn`` with a feedback condition and ``--teacher name``."""
    return lambda w, t: [
        "learn", "--out", f"{t}/p.json", "--condition", "hd-rl-fb", "--teacher", name
    ]  # fmt: skip


def learn_with_teacher_option(option: str) -> Callable[[dict[str, Path], Path], list[str]]:
    """``learn`` with the simulated teacher and one ``--teacher-option``."""
    return lambda w, t: [
        "learn", "--out", f"{t}/p.json", "--condition", "hd-rl-fb", "--teacher-option", option
    ]  # fmt: skip


def learn_with_vocabulary(
    text: str | bytes, *before: str, condition: str = "hd-rl-fb"
) -> Callable[[dict[str, Path], Path], list[str]]:
    """A case's argv: ``learn`` with a simulated teacher given the vocabulary ``text``."""
    return lambda w, t: [
        "learn",
        *before,
        "--out",
        f"{t}/p.json",
        "--condition",
        condition,
        "--teacher-option",
        f"vocabulary={vocabulary(t, text)}",
    ]


QUALIFIER = '[[entry]]\nphrase = "good"\nkind = "qualifier"\nreward = {}\n'
COMMAND = '[[entry]]\nphrase = "zap"\nkind = "command"\ncommand = "{}"\n'

# Each case: (name, a function (world, tmp) -> argv, words the error line must hold).
Case = tuple[str, Callable[[dict[str, Path], Path], list[str]], str]
CASES: list[Case] = [
    # -- values that would reach a library unchecked
    (
        "negative seed, learn",
        lambda w, t: ["learn", "--out", f"{t}/p.json", "--seed", "-1"],
        "--seed -1",
    ),
    (
        "negative seed, demos make",
        lambda w, t: ["demos", "make", "--out", f"{t}/d", "--seed", "-7"],
        "--seed -7",
    ),
    (
        "seed 2^63, evaluate",
        lambda w, t: ["evaluate", "--policy", str(w["policy"]), "--seed", str(2**63)],
        "2^63-1",
    ),
    (
        "seed 2^64, experiment",
        lambda w, t: ["experiment", "paper", "--out", f"{t}/x", "--seed", str(2**64)],
        "--seed",
    ),
    (
        "session id 2^63",
        lambda w, t: ["sessions", "show", str(2**63), "--store", str(w["store"])],
        "session id",
    ),
    (
        "absurd episodes, evaluate",
        lambda w, t: ["evaluate", "--policy", str(w["policy"]), "--episodes", str(10**12)],
        "--episodes",
    ),
    (
        "absurd episodes, learn",
        lambda w, t: ["learn", "--out", f"{t}/p.json", "--episodes", str(10**9)],
        "--episodes",
    ),
    (
        "absurd count, demos make",
        lambda w, t: ["demos", "make", "--out", f"{t}/d", "--count", str(10**8)],
        "--count",
    ),
    (
        "simulation seconds nan",
        lambda w, t: ["learn", "--out", f"{t}/p.json", "--simulation-seconds", "nan"],
        "finite",
    ),
    (
        "simulation seconds inf",
        lambda w, t: ["experiment", "paper", "--out", f"{t}/x", "--simulation-seconds", "inf"],
        "finite",
    ),
    ("teacher option NaN", learn_with_teacher_option("rate=NaN"), "finite"),
    (
        "teacher option inf, the longest answer",  # it used to end in a traceback
        learn_with_teacher_option("max_answer=inf"),
        "max_answer must be a finite number",
    ),
    (
        "teacher option nan, a spread",
        lambda w, t: ["experiment", "paper", "--out", f"{t}/x", "--teacher-option", "floor=nan"],
        "floor must be a finite number",
    ),
    (
        "snapshot tasks 0",  # named by its flag, as the range checks name theirs
        lambda w, t: ["experiment", "paper", "--out", f"{t}/x", "--snapshot-tasks", "0"],
        "snapshot_tasks (--snapshot-tasks) must be at least 1, not 0",
    ),
    (
        "the console's teacher without its console",  # it waited for answers nobody could give
        learn_with_teacher("console"),
        "teachrl console --condition hd-rl-fb",
    ),
    # -- files whose contents are not what they claim
    (
        "vocabulary not UTF-8",
        learn_with_vocabulary(bytes([0xFF, 0xFE, 0x00, 0x81]) * 20),
        "not UTF-8",
    ),
    (
        "vocabulary reward nan",
        learn_with_vocabulary(QUALIFIER.format("nan"), condition="hd-s-rl-fb"),
        "finite",
    ),
    (
        "vocabulary reward -inf",
        learn_with_vocabulary(QUALIFIER.format("-inf")),
        "finite",
    ),
    (
        "store where no file can be made",
        lambda w, t: ["learn", "--out", f"{t}/p.json", "--store", "/proc/teachrl.sqlite"],
        "cannot open or create a session database there",
    ),
    (
        "vocabulary command no r-action of the task",
        learn_with_vocabulary(COMMAND.format("fly(away)")),
        "fly(away) is not an r-action of task pickplace",
    ),
    (
        "vocabulary of another task",
        learn_with_vocabulary(
            COMMAND.format("move(up)"), "--task", "navigation", "--env", "practice"
        ),
        "move(up) is not an r-action of task navigation",
    ),
    (
        "policy version 0",
        lambda w, t: [
            "evaluate",
            "--policy",
            str(edited_policy(w, t, lambda d: d.update(version=0))),
        ],
        "version 0",
    ),
    (
        "policy version -5",
        lambda w, t: ["policy", "show", str(edited_policy(w, t, lambda d: d.update(version=-5)))],
        "version -5",
    ),
    (
        "policy NaN Q",
        lambda w, t: [
            "evaluate",
            "--policy",
            str(edited_policy(w, t, lambda d: first_action(d).update(q=float("nan")))),
        ],
        "Q = nan",
    ),
    (
        "policy r-state a string",  # it was read as the atoms o, o, p, s
        lambda w, t: [
            "evaluate",
            "--policy",
            str(edited_policy(w, t, lambda d: d["table"]["states"][0].update(rstate="oops"))),
        ],
        "an r-state is a list of atoms, not 'oops'",
    ),
    (
        "policy precondition a string",
        lambda w, t: [
            "evaluate",
            "--policy",
            str(edited_policy(w, t, lambda d: first_action(d).update(preconditions="oops"))),
        ],
        "precondition atom o is none",
    ),
    (
        "policy unknown r-action",
        lambda w, t: [
            "policy",
            "show",
            str(edited_policy(w, t, lambda d: first_action(d).update(raction="fly(away)"))),
        ],
        "fly(away)",
    ),
    (
        "policy 100,000 deep",
        lambda w, t: ["evaluate", "--policy", str(vocabulary(t, "[" * 100_000 + "]" * 100_000))],
        "deeper",
    ),
    (
        "policy not UTF-8",
        lambda w, t: ["policy", "show", str(vocabulary(t, b"\xff\xfe{\x00"))],
        "not UTF-8",
    ),
    (
        "teach over a taught policy without --resume",  # it was overwritten without a word
        lambda w, t: ["teach", "--out", str(w["policy"])],
        "add --resume to go on teaching it",
    ),
    (
        "experiment paper --out empty",  # it wrote the experiment into the current directory
        lambda w, t: ["experiment", "paper", "--env", "kinematic", "--out", ""],
        "give a directory of its own",
    ),
    (
        "experiment paper --out a file",  # it said: cannot create (File exists)
        lambda w, t: ["experiment", "paper", "--env", "kinematic", "--out", str(w["policy"])],
        "exists and is not a directory",
    ),
    (
        "experiment peers --out empty",
        lambda w, t: ["experiment", "peers", "--quick", "--methods", "hd-rl", "--out", ""],
        "give a directory of its own",
    ),
    (
        "policy with no r-states",  # it loaded as an empty table, and failed every episode
        lambda w, t: [
            "evaluate",
            "--policy",
            str(edited_policy(w, t, lambda d: d["table"].update(states=[]))),
        ],
        "holds no r-states",
    ),
    (
        "a policy given as demonstrations",  # it was read as a motion-capture CSV
        lambda w, t: ["demos", "show", str(w["policy"])],
        "is a JSON file, not demonstrations",
    ),
    (
        "--rooms empty",  # it said: cannot read room file .
        lambda w, t: ["learn", "--task", "navigation", "--rooms", "", "--out", f"{t}/p.json"],
        "--rooms is empty",
    ),
    (
        "--teacher-option with no teacher",  # it was accepted, and did nothing
        lambda w, t: [
            "learn",
            "--out",
            f"{t}/p.json",
            "--condition",
            "hd-rl",
            "--teacher-option",
            "floor=0",
        ],
        "condition hd-rl has no teacher",
    ),
    (
        "--demos-from for a condition without demonstrations",  # it was ignored, even missing
        lambda w, t: [
            "learn",
            "--out",
            f"{t}/p.json",
            "--condition",
            "rl",
            "--demos-from",
            f"{t}/nowhere",
        ],
        "condition rl learns without demonstrations",
    ),
    (
        "teach over an interrupted learn run",  # it was called a taught policy
        lambda w, t: ["teach", "--out", str(checkpoint(w, t))],
        "continue it with teachrl learn --resume",
    ),
    (
        "teach --resume over an interrupted learn run",  # it ended the run, keeping nothing of it
        lambda w, t: ["teach", "--resume", "--out", str(checkpoint(w, t))],
        "continue it with teachrl learn --resume",
    ),
    (
        "teach --resume in other rooms",  # it went on without a word
        lambda w, t: [
            "teach",
            "--task",
            "navigation",
            "--rooms",
            "plain",
            "--resume",
            "--out",
            str(
                edited_policy(
                    w,
                    t,
                    lambda d: d["meta"].update(
                        condition="teach", task_options={"rooms": "furnished"}
                    ),
                )
            ),
        ],
        "--rooms furnished, not plain",
    ),
    (
        "unknown device, experiment peers",  # it used to fail after the first runs were saved
        lambda w, t: ["experiment", "peers", "--quick", "--out", f"{t}/pq", "--device", "tpu"],
        "--device 'tpu'",
    ),
    (
        "dataset of another task, learn",  # it used to end in a KeyError
        lambda w, t: [
            "learn",
            "--task",
            "navigation",
            "--demos-from",
            str(w["dataset"]),
            "--out",
            f"{t}/p.json",
            "--store",
            f"{t}/s.sqlite",
        ],
        "holds pickplace demonstrations, not navigation",
    ),
    (
        "dataset metadata a list",
        lambda w, t: ["demos", "show", str(edit_metadata(copied_dataset(w, t), lambda m: [m]))],
        "not an object",
    ),
    (
        "dataset meta a list",
        lambda w, t: [
            "demos",
            "show",
            str(edit_metadata(copied_dataset(w, t), lambda m: m.update(teachrl_meta="[1]"))),
        ],
        "teachrl_meta is not an object",
    ),
    (
        "dataset negative episodes",
        lambda w, t: [
            "demos",
            "show",
            str(edit_metadata(copied_dataset(w, t), lambda m: m.update(total_episodes=-3))),
        ],
        "total_episodes",
    ),
    (
        "dataset broken episode meta",
        lambda w, t: [
            "learn",
            "--out",
            f"{t}/p.json",
            "--demos-from",
            str(
                edit_episode(
                    copied_dataset(w, t), lambda g: g.attrs.modify("teachrl_meta", '{"strategy": ')
                )
            ),
        ],
        "episode 0 meta",
    ),
    (
        "dataset observations too narrow",
        lambda w, t: [
            "demos",
            "show",
            str(
                edit_episode(
                    copied_dataset(w, t),
                    lambda g: replace_dataset(
                        g, "observations", np.asarray(g["observations"])[:, :7]
                    ),
                )
            ),
        ],
        "observations of shape",
    ),
    (
        "dataset actions too wide",
        lambda w, t: [
            "demos",
            "show",
            str(
                edit_episode(
                    copied_dataset(w, t),
                    lambda g: replace_dataset(
                        g, "actions", np.hstack([np.asarray(g["actions"])] * 2)
                    ),
                )
            ),
        ],
        "actions of shape",
    ),
    (
        "dataset times shorter than observations",
        lambda w, t: [
            "demos",
            "show",
            str(
                edit_episode(
                    copied_dataset(w, t),
                    lambda g: replace_dataset(
                        g["infos"], "time", np.asarray(g["infos"]["time"])[:-4]
                    ),
                )
            ),
        ],
        "times",
    ),
    (
        "dataset NaN observation",
        lambda w, t: [
            "learn",
            "--out",
            f"{t}/p.json",
            "--demos-from",
            str(
                edit_episode(
                    copied_dataset(w, t), lambda g: g["observations"].__setitem__((3, 2), np.nan)
                )
            ),
        ],
        "not finite",
    ),
    (
        "dataset flipped bytes",
        lambda w, t: ["demos", "show", str(flip_bytes(copied_dataset(w, t)))],
        "dataset",
    ),
    (
        "experiment.json edited by hand",
        lambda w, t: _paper_over(t, {"identity": ["seed", 0], "sessions": "many"}),
        "not an experiment file",
    ),
    (
        "experiment.json 100,000 deep",
        lambda w, t: _paper_over(t, "[" * 100_000),
        "experiment file",
    ),
    (
        "experiment.json cut off",
        lambda w, t: _paper_over(t, '{"identity": {"seed"'),
        "at line 1); restore it, or give another --out",
    ),
    # -- a policy --out that is another file the command reads or writes (audit-cli)
    (
        "learn --out the --store",  # the policy was saved over the session just recorded
        lambda w, t: ["learn", "--out", f"{t}/runs.sqlite", "--store", f"{t}/runs.sqlite"],
        "is also the --store: the policy would be written over it; give another --out",
    ),
    (
        "learn --out a session database",  # it was replaced by the policy, exit 0
        lambda w, t: ["learn", "--out", str(w["store"]), "--no-record"],
        "holds no policy teachrl can write over (it is a SQLite database)",
    ),
    (
        "learn --out its own --demos-from CSV",  # the demonstrations were replaced
        lambda w, t: ["learn", "--demos-from", _copy(EXAMPLE, t), "--out", _copy(EXAMPLE, t)],
        "is also the --demos-from",
    ),
    (
        "teach --out a session database",  # it said: holds a policy, add --resume
        lambda w, t: ["teach", "--out", str(w["store"])],
        "holds no policy teachrl can write over (it is a SQLite database)",
    ),
    (
        "teach --out the --store",
        lambda w, t: ["teach", "--out", f"{t}/runs.sqlite", "--store", f"{t}/runs.sqlite"],
        "is also the --store",
    ),
    (
        "teach --demos beside --policy",  # the demonstrations were not made, without a word
        lambda w, t: ["teach", "--demos", "3", "--policy", str(w["policy"])],
        "--demos is for a start without a policy (--policy is the start): drop --demos",
    ),
    (
        "speaker profile a policy",  # it said: delete it
        lambda w, t: ["teach", "--voice", "--speaker", str(w["policy"])],
        "not a teachrl speaker profile; give another --speaker file",
    ),
    (
        "teacher vocabulary option empty",  # it said: cannot read vocabulary .: Is a directory
        lambda w, t: [
            "learn",
            "--condition",
            "hd-rl-fb",
            "--teacher-option",
            "vocabulary=",
            "--no-record",
            "--out",
            f"{t}/p.json",
        ],
        "--teacher-option vocabulary= names no file; give vocabulary=FILE.toml",
    ),
    (
        "hear --raw one byte",  # it said: no speech found in 0.0 s of audio, exit 0
        lambda w, t: ["hear", "--raw", str(vocabulary(t, b"a"))],
        "holds no audio (1 bytes)",
    ),
    # -- output paths, checked before the work
    ("--out an existing directory", lambda w, t: ["learn", "--out", str(t)], "is a directory"),
    ("--out empty", lambda w, t: ["learn", "--out", ""], "empty file name"),
    ("--out a device", lambda w, t: ["learn", "--out", "/dev/full"], "not a regular file"),
    (
        "--out under a file",
        lambda w, t: ["learn", "--out", f"{w['policy']}/p.json"],
        "is not a directory",
    ),
    (
        "--out under a dangling link",
        lambda w, t: ["learn", "--out", f"{_link(t, '/nonexistent')}/p.json"],
        "is not a directory",
    ),
    (
        "demos make --out under a dangling link",
        lambda w, t: ["demos", "make", "--out", f"{_link(t, '/nonexistent')}/d"],
        "is not a directory",
    ),
    (
        "--out symlink to a device",
        lambda w, t: ["learn", "--out", str(_link(t, "/dev/null"))],
        "not a regular file",
    ),
    (
        "--video a directory",
        lambda w, t: ["evaluate", "--policy", str(w["policy"]), "--video", str(t)],
        "directory",
    ),
    ("demos make --out empty", lambda w, t: ["demos", "make", "--out", ""], "empty directory"),
    (
        "demos import a policy",  # it said: missing column(s)
        lambda w, t: ["demos", "import", str(w["policy"]), "--out", f"{t}/d"],
        "is a JSON file, not demonstrations",
    ),
    (
        "demos import --out under a file",
        lambda w, t: ["demos", "import", str(EXAMPLE), "--out", f"{w['policy']}/d"],
        "is not a directory",
    ),
    ("teach --out a device", lambda w, t: ["teach", "--out", "/dev/zero"], "not a regular file"),
    (
        "experiment --out a demonstrations dataset",  # its files went in among the dataset's
        lambda w, t: ["experiment", "paper", "--env", "kinematic", "--out", str(w["dataset"])],
        "holds other files and no experiment",
    ),
    (
        "experiment --address without the ray backend",  # it ran here, ignoring the cluster
        lambda w, t: ["experiment", "paper", "--out", f"{t}/x", "--address", "1.2.3.4:6379"],
        "add --backend ray",
    ),
    (
        "learn --practice-first option for a condition without practice",  # ignored before
        lambda w, t: [
            "learn",
            "--out",
            f"{t}/p.json",
            "--condition",
            "hd-rl",
            "--practice-first",
            "9",
        ],
        "--practice-first: condition hd-rl has no simulated practice",
    ),
    (
        "learn --simulation-seconds for a condition without practice",  # ignored before
        lambda w, t: [
            "learn",
            "--out",
            f"{t}/p.json",
            "--condition",
            "rl",
            *["--simulation-seconds", "9"],
        ],
        "--simulation-seconds: condition rl has no simulated practice",
    ),
    (
        "learn --demos for a condition without demonstrations",  # ignored before
        lambda w, t: ["learn", "--out", f"{t}/p.json", "--condition", "rl-fb", "--demos", "3"],
        "--demos: condition rl-fb learns without demonstrations",
    ),
    # -- usage errors: one line, the parser's suggestion kept
    (
        "unknown option",
        lambda w, t: ["learn", "--episdoes", "3", "--out", f"{t}/p.json"],
        "Possible options: --episodes",
    ),
    ("unknown command", lambda w, t: ["evalute"], "Did you mean 'evaluate'"),
    ("missing required option", lambda w, t: ["evaluate"], "Missing option '--policy'"),
    (
        "not a number",
        lambda w, t: ["learn", "--out", f"{t}/p.json", "--episodes", "ten"],
        "--episodes",
    ),
    (
        "float for an int",
        lambda w, t: ["demos", "make", "--out", f"{t}/d", "--count", "2.5"],
        "--count",
    ),
    # -- a stdin that is not a terminal
    ("teach without a terminal", lambda w, t: ["teach", "--episodes", "1"], "not a terminal"),
    (
        "demos record without a terminal",
        lambda w, t: ["demos", "record", "--out", f"{t}/d"],
        "not a terminal",
    ),
    (
        "learn --teacher keyboard without a terminal",
        learn_with_teacher("keyboard"),
        "not a terminal",
    ),
]


def _paper_over(tmp: Path, document: object) -> list[str]:
    """``experiment paper`` into a directory whose ``experiment.json`` holds ``document``."""
    return [
        "experiment",
        "paper",
        "--env",
        "kinematic",
        "--out",
        str(_experiment_dir(tmp, document)),
    ]


def _experiment_dir(tmp: Path, document: object) -> Path:
    out = tmp / "exp"
    out.mkdir()
    text = document if isinstance(document, str) else json.dumps(document)
    (out / "experiment.json").write_text(text)
    return out


def _copy(source: Path, tmp: Path) -> str:
    """``source`` copied into ``tmp`` (the same path each call)."""
    copy = tmp / source.name
    if not copy.exists():
        copy.write_bytes(source.read_bytes())
    return str(copy)


def _link(tmp: Path, target: str) -> Path:
    link = tmp / "link.json"
    link.symlink_to(target)
    return link


@pytest.mark.parametrize(("name", "make", "message"), CASES, ids=[c[0] for c in CASES])
def test_a_bad_input_is_one_error_line_and_changes_nothing(
    world: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    name: str,
    make: Callable[[dict[str, Path], Path], list[str]],
    message: str,
) -> None:
    case_dir = tmp_path / "case"
    case_dir.mkdir()
    args = make(world, case_dir)
    monkeypatch.chdir(case_dir)
    before = snapshot(world["root"], case_dir)
    code, err = run(args, capsys)
    assert_one_line_error(code, err, message)
    assert snapshot(world["root"], case_dir) == before


def test_every_issue_class_has_several_examples() -> None:
    """The suite keeps at least three examples of each class of the issue."""
    classes = {
        "values": ("seed", "episodes", "count", "seconds", "option", "session id"),
        "files": ("vocabulary", "policy", "dataset", "experiment.json"),
        "paths": ("--out", "--video"),
        "usage": ("unknown", "missing", "number", "float"),
        "stdin": ("terminal",),
    }
    for words in classes.values():
        assert sum(any(w in name for w in words) for name, _, _ in CASES) >= 3, words


def test_a_refused_experiment_writes_no_experiment_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bad teacher option is refused before experiment.json exists, so the corrected run
    is not refused for 'other settings'."""
    out = tmp_path / "exp"
    args = ["experiment", "paper", "--env", "kinematic", "--out", str(out)]
    code, err = run([*args, "--teacher-option", "misrecognition=2"], capsys)
    assert_one_line_error(code, err, "misrecognition")
    assert not (out / "experiment.json").exists()
    code, err = run([*args, "--teacher-option", "bogus=1"], capsys)
    assert_one_line_error(code, err, "unknown option 'bogus'")
    assert not (out / "experiment.json").exists()


@contextlib.contextmanager
def lock_held(make_lock: str) -> Iterator[subprocess.Popen[str]]:
    """Another process holding the lock that the Python expression ``make_lock`` builds."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from pathlib import Path\n"
            "from teachrl.storage.files import DirectoryLock, output_lock\n"
            f"{make_lock}.acquire()\n"
            "print('locked', flush=True)\n"
            "time.sleep(30)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        yield holder
    finally:
        holder.kill()
        holder.wait()


def test_two_experiments_into_one_out_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A directory another run holds (its lock) is refused on one line; its files untouched."""
    out = tmp_path / "exp"
    out.mkdir()
    with lock_held(f"DirectoryLock({str(out)!r})"):
        before = snapshot(out)
        code, err = run(["experiment", "paper", "--env", "kinematic", "--out", str(out)], capsys)
        assert_one_line_error(code, err, "another experiment is running there")
        assert snapshot(out) == before


@pytest.mark.parametrize(
    "command",
    [["learn", "--episodes", "1", "--demos", "1", "--no-record"], ["teach"], ["console"]],
    ids=["learn", "teach", "console"],
)
def test_two_runs_saving_one_policy_are_refused(
    command: list[str], world: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A policy file another run is saving to is refused on one line, before any work (two
    learns into one --out both ran, and the last to save won); the file is untouched."""
    out = tmp_path / "policy.json"
    out.write_bytes(world["policy"].read_bytes())  # a learned policy: learn would replace it
    before = snapshot(tmp_path)
    with lock_held(f"output_lock(Path({str(out)!r}))"):
        code, err = run([*command, "--out", str(out)], capsys)
        assert_one_line_error(code, err, "another run (learn, teach or console) is saving to it")
        assert snapshot(tmp_path) == before


def test_a_killed_runs_output_lock_is_taken_over_and_removed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The lock a killed run leaves beside its --out does not block the next run, which
    removes it when done; a run saving to another file in the same directory is not blocked."""
    out = tmp_path / "policy.json"
    args = ["learn", "--episodes", "1", "--demos", "1", "--no-record"]
    with lock_held(f"output_lock(Path({str(out)!r}))"):
        assert run([*args, "--out", str(tmp_path / "other.json")], capsys)[0] == 0
    # the holder was killed (kill -9): its lock file stays, its lock is gone
    assert (tmp_path / ".policy.json.lock").exists()
    assert run([*args, "--out", str(out)], capsys)[0] == 0
    assert out.is_file()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_an_out_in_a_directory_not_made_yet_is_made(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--out new/dir/p.json`` named the lock beside it ("cannot lock"), where ``demos make``
    and ``--store`` make the directories they write in."""
    out = tmp_path / "new" / "dir" / "p.json"
    code, err = run(
        ["learn", "--episodes", "1", "--demos", "1", "--no-record", "--out", str(out)], capsys
    )
    assert code == 0, err
    assert out.is_file()


def test_the_store_stays_readable_after_each_failure(
    world: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The session store used by the cases is still a consistent database with its session
    (each case also checks that no file under the world changed)."""
    (make,) = [m for n, m, _ in CASES if n == "session id 2^63"]  # the case that opens it
    assert run(make(world, tmp_path), capsys)[0] != 0  # again: xdist may run it elsewhere
    assert stored_sessions(world["store"]) == 1


def test_atomic_writes_go_through_a_symlink(tmp_path: Path) -> None:
    from teachrl.storage.files import write_text_atomic

    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_text_atomic(link, "new")
    assert link.is_symlink() and target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "real.json"]


def test_a_ctrl_c_no_command_reports_itself_still_gets_its_line(
    world: dict[str, Path], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """typer turns a Ctrl-C into exit code 130 without a word; every command says it."""
    import teachrl.cli.learning as learning

    def stopped(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(learning, "evaluate", stopped)
    code, err = run(["evaluate", "--policy", str(world["policy"]), "--episodes", "3"], capsys)
    assert (code, err.strip()) == (130, "interrupted: stopped before it finished")
    # demos make says what it kept: nothing, as it writes its dataset whole at the end.
    import teachrl.cli.demos as demos

    monkeypatch.setattr(demos, "make_demonstrations", stopped)
    code, err = run(["demos", "make", "--out", "d"], capsys)
    assert (code, err.strip()) == (
        130,
        "interrupted: nothing was saved to d: the demonstrations are written when all are made",
    )


def test_demos_record_refuses_a_vocabulary_with_no_command(tmp_path: Path) -> None:
    """Only qualifiers: no key could move the robot (it used to open, with an empty keys line)."""
    from teachrl.errors import UserError
    from teachrl.session.recording import RecordConfig, record_demonstrations

    words = vocabulary(tmp_path, QUALIFIER.format(10))
    with pytest.raises(UserError, match="no command for any of the r-actions") as info:
        record_demonstrations(RecordConfig(out=tmp_path / "d", vocabulary=words))
    assert str(info.value).startswith(f"{words}: ") and "move(up)" in str(info.value)
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    "command",
    [
        ["learn", "--env", "fetch", "--condition", "rl", "--episodes", "1", "--out", "p.json"],
        ["experiment", "paper", "--env", "fetch", "--reps", "1", "--out", "exp"],
    ],
    ids=["learn", "experiment"],
)
def test_an_invalid_mujoco_gl_is_one_line(tmp_path: Path, command: list[str]) -> None:
    """MuJoCo checks MUJOCO_GL when it is imported: a fresh process, as the user's."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": "bogus"}
    done = subprocess.run(
        [sys.executable, "-c", "from teachrl.cli import main; main()", *command, "--no-record"]
        if command[0] == "learn"
        else [sys.executable, "-c", "from teachrl.cli import main; main()", *command],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "error: invalid value for environment variable MUJOCO_GL: bogus: set it to egl or "
        "osmesa, or leave it unset"
    ]
    assert list(tmp_path.iterdir()) == []  # nothing written: no policy, no experiment.json


def test_a_failed_offscreen_context_is_one_line(world: dict[str, Path], tmp_path: Path) -> None:
    """Rendering on a GPU that is not there: the one line, without the half-made GL objects'
    teardown tracebacks that used to follow it."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "99"}
    args = ["evaluate", "--policy", str(world["policy"]), "--env", "fetch", "--episodes", "1"]
    done = subprocess.run(
        [sys.executable, "-c", "from teachrl.cli import main; main()", *args,
         "--video", str(tmp_path / "v.mp4")],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert_one_line_error(done.returncode, done.stderr, "offscreen rendering failed")
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ("UPDATE episodes SET interventions = '{bad'", "interventions is '{bad', not a JSON"),
        ("UPDATE episodes SET robot_time = 'x'", "robot_time is 'x', not a number"),
    ],
    ids=["interventions not JSON", "robot time a text"],
)
def test_sessions_show_of_an_edited_row_is_one_line(
    world: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit: str,
    message: str,
) -> None:
    """A store whose rows hold what teachrl never writes (SQLite keeps a text in a REAL
    column) ended sessions show in a traceback (JSONDecodeError, a format code error)."""
    store = tmp_path / "edited.sqlite"
    store.write_bytes(world["store"].read_bytes())
    conn = sqlite3.connect(store)
    conn.execute(edit)
    conn.commit()
    conn.close()
    for args in (["sessions", "show", "1"], ["sessions", "show", "1", "--json"]):
        code, err = run([*args, "--store", str(store)], capsys)
        assert_one_line_error(code, err, message)


@pytest.mark.parametrize(
    ("module", "spec", "message"),
    [
        (
            "import sys\nsys.exit(0)\n",
            "mine=bad:Task",
            "cannot load bad:Task (it called sys.exit(0))",
        ),
        ("def Task():\n    return None\n", "mine=bad:Task", "its factory Task returned None"),
        ("import sys\nTask = sys.exit\n", "bad:Task", "unknown task 'mine'"),
    ],
    ids=["sys.exit on import", "factory returns None", "factory is sys.exit"],
)
def test_a_users_task_module_that_exits_or_returns_none_is_one_line(
    tmp_path: Path, module: str, spec: str, message: str
) -> None:
    """TEACHRL_TASKS naming a module that calls sys.exit() ended every command that looked a
    task up with that exit code and no word (exit 0: a success); a factory returning None
    was said to make 'task None, whose name cannot be changed'. A fresh process: the
    plugins are loaded once."""
    import os

    (tmp_path / "bad.py").write_text(module)
    env = {**os.environ, "TEACHRL_TASKS": spec}
    done = subprocess.run(
        [sys.executable, "-c", "from teachrl.cli import main; main()", "demos", "make",
         "--task", "mine", "--out", "d"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert_one_line_error(done.returncode, done.stderr, message)
