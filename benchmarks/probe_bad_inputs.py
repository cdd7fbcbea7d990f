"""A fresh probe of bad inputs: the classes of issue 17, with examples the test suite does not use.

Each probe runs the real ``teachrl`` command in a subprocess (stdin from /dev/null unless the
probe says otherwise, 60 s limit) and is scored on the README's promise: exit code 2, exactly
one line on stderr starting with ``error:``, no traceback, no boxed panel, and every file that
existed before byte for byte the same after. It prints one line per failing probe and the
counts::

    python benchmarks/probe_bad_inputs.py         # all probes
    python benchmarks/probe_bad_inputs.py -v      # every probe with its error line
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import wave
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

import teachrl

PYTHON = [sys.executable, "-c", "from teachrl.cli import main; main()"]
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(Path(teachrl.__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]
)
LIMIT = 60.0
"""Seconds before a probe counts as hanging."""


@dataclass
class Probe:
    """One bad input: its class, a name, and how to build its command line in a directory."""

    kind: str
    name: str
    args: Callable[[Path], list[str]]
    stdin: str | None = None
    """Text piped to stdin (None: /dev/null)."""


@dataclass
class Outcome:
    probe: Probe
    code: int | None
    err: str
    seconds: float
    changed: bool

    @property
    def hung(self) -> bool:
        return self.code is None

    @property
    def traceback(self) -> bool:
        return "Traceback (most recent call last)" in self.err

    @property
    def lines(self) -> list[str]:
        return [line for line in self.err.strip().splitlines() if line.strip()]

    @property
    def one_line(self) -> bool:
        return len(self.lines) == 1 and self.lines[0].startswith("error: ") and "╭" not in self.err

    @property
    def ok(self) -> bool:
        return self.code == 2 and self.one_line and not self.traceback and not self.changed


# -- the material: good files, then broken copies -------------------------------------------


def setup(root: Path) -> None:
    """A policy, a dataset, a session store and a short WAV in ``root``."""
    run = [*PYTHON, "learn", "--episodes", "2", "--demos", "1", "--out", "policy.json"]
    subprocess.run([*run, "--store", "s.sqlite"], cwd=root, check=True, capture_output=True)
    subprocess.run(
        [*PYTHON, "demos", "make", "--count", "2", "--seed", "9", "--out", "dataset"],
        cwd=root,
        check=True,
        capture_output=True,
    )
    with wave.open(str(root / "quiet.wav"), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(np.zeros(8000, dtype=np.int16).tobytes())


def write(root: Path, name: str, data: str | bytes) -> str:
    path = root / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return str(path)


def policy(root: Path, change: Callable[[dict], object]) -> str:
    doc = json.loads((root / "policy.json").read_text())
    new = change(doc)
    return write(root, "edited-policy.json", json.dumps(doc if new is None else new))


def any_action(doc: dict) -> dict:
    return next(a for s in doc["table"]["states"] for a in s["actions"])


def dataset(
    root: Path,
    metadata: Callable[[dict], object] | None = None,
    episode: Callable[[h5py.Group], None] | None = None,
    raw: Callable[[bytes], bytes] | None = None,
) -> str:
    path = root / "edited-dataset"
    if path.exists():
        shutil.rmtree(path)
    shutil.copytree(root / "dataset", path)
    data = path / "data"
    if metadata is not None:
        meta = json.loads((data / "metadata.json").read_text())
        new = metadata(meta)
        (data / "metadata.json").write_text(json.dumps(meta if new is None else new))
    if episode is not None:
        with h5py.File(data / "main_data.hdf5", "r+") as f:
            episode(f["episode_1"])
    if raw is not None:
        (data / "main_data.hdf5").write_bytes(raw((data / "main_data.hdf5").read_bytes()))
    return str(path)


def swap(group: h5py.Group, name: str, values: np.ndarray) -> None:
    del group[name]
    group.create_dataset(name, data=values)


def resume_experiment(root: Path, text: str | bytes) -> list[str]:
    """``experiment paper`` resuming a directory whose ``experiment.json`` holds ``text``."""
    out = root / "exp"
    out.mkdir(exist_ok=True)
    write(out, "experiment.json", text)
    return ["experiment", "paper", "--env", "kinematic", "--out", str(out)]


VOCAB = '[[entry]]\nphrase = "fine"\nkind = "qualifier"\nreward = {}\n'
FB = ["--condition", "hd-s-rl-fb"]


def learn(*extra: str) -> Callable[[Path], list[str]]:
    return lambda r: ["learn", "--out", str(r / "new.json"), *extra]


PROBES: list[Probe] = [
    # values
    Probe("value", "teach --seed -42", lambda r: ["teach", "--seed", "-42"]),
    Probe(
        "value",
        "experiment --seed -3",
        lambda r: ["experiment", "paper", "--seed", "-3", "--out", str(r / "x")],
    ),
    Probe(
        "value",
        "demos make --seed 2^63+5",
        lambda r: ["demos", "make", "--seed", str(2**63 + 5), "--out", str(r / "d")],
    ),
    Probe(
        "value",
        "evaluate --seed -2^63",
        lambda r: ["evaluate", "--policy", str(r / "policy.json"), "--seed", str(-(2**63))],
    ),
    Probe("value", "learn --demos 10^6", learn("--demos", str(10**6))),
    Probe(
        "value",
        "experiment --reps 10^9",
        lambda r: ["experiment", "paper", "--reps", str(10**9), "--out", str(r / "x")],
    ),
    Probe(
        "value",
        "evaluate --episodes 99999999",
        lambda r: ["evaluate", "--policy", str(r / "policy.json"), "--episodes", "99999999"],
    ),
    Probe("value", "learn --simulation-seconds -inf", learn("--simulation-seconds", "-inf")),
    Probe(
        "value",
        "experiment --simulation-seconds nan",
        lambda r: ["experiment", "paper", "--simulation-seconds", "nan", "--out", str(r / "x")],
    ),
    Probe("value", "teach --speed inf", lambda r: ["teach", "--speed", "inf"]),
    Probe("value", "teach --ask-timeout nan", lambda r: ["teach", "--ask-timeout", "nan"]),
    Probe("value", "teacher option 1e999", learn(*FB, "--teacher-option", "misrecognition=1e999")),
    Probe("value", "teacher option 2^64", learn(*FB, "--teacher-option", f"half_life={2**64}")),
    Probe(
        "value",
        "sessions show -1",
        lambda r: ["sessions", "show", "-1", "--store", str(r / "s.sqlite")],
    ),
    Probe(
        "value",
        "demos record --count 10^9",
        lambda r: ["demos", "record", "--count", str(10**9), "--out", str(r / "d")],
    ),
    Probe("value", "hear --rate -5", lambda r: ["hear", str(r / "quiet.wav"), "--rate", "-5"]),
    # files
    Probe(
        "file",
        "vocabulary reward +inf",
        lambda r: learn(
            *FB, "--teacher-option", f"vocabulary={write(r, 'v.toml', VOCAB.format('+inf'))}"
        )(r),
    ),
    Probe(
        "file",
        "vocabulary reward 1e300",
        lambda r: learn(
            *FB, "--teacher-option", f"vocabulary={write(r, 'v.toml', VOCAB.format('1e300'))}"
        )(r),
    ),
    Probe(
        "file",
        "vocabulary in UTF-16",
        lambda r: learn(
            *FB,
            "--teacher-option",
            f"vocabulary={write(r, 'v.toml', VOCAB.format('5').encode('utf-16'))}",
        )(r),
    ),
    Probe(
        "file",
        "vocabulary 50,000 nested arrays",
        lambda r: learn(
            *FB,
            "--teacher-option",
            f"vocabulary={write(r, 'v.toml', 'x = ' + '[' * 50_000 + ']' * 50_000)}",
        )(r),
    ),
    Probe(
        "file",
        "policy version 0.5",
        lambda r: ["policy", "show", policy(r, lambda d: d.update(version=0.5))],
    ),
    Probe(
        "file",
        "policy version true",
        lambda r: ["evaluate", "--policy", policy(r, lambda d: d.update(version=True))],
    ),
    Probe(
        "file",
        "policy Q Infinity",
        lambda r: [
            "evaluate",
            "--policy",
            policy(r, lambda d: any_action(d).update(q=float("inf"))),
        ],
    ),
    Probe(
        "file",
        "policy table a string",
        lambda r: ["policy", "show", policy(r, lambda d: d.update(table="x"))],
    ),
    Probe(
        "file",
        "policy actions of numbers",
        lambda r: [
            "evaluate",
            "--policy",
            policy(r, lambda d: d["table"]["states"][0].update(actions=[1, 2])),
        ],
    ),
    Probe(
        "file",
        "policy 50,000 nested objects",
        lambda r: ["policy", "show", write(r, "deep.json", '{"a":' * 50_000 + "1" + "}" * 50_000)],
    ),
    Probe(
        "file",
        "policy in Latin-1",
        lambda r: [
            "evaluate",
            "--policy",
            write(
                r, "latin.json", '{"format": "teachrl-policy", "n": "caf\xe9"}'.encode("latin-1")
            ),
        ],
    ),
    Probe(
        "file",
        "dataset metadata null",
        lambda r: ["demos", "show", dataset(r, metadata=lambda m: "null")],
    ),
    Probe(
        "file",
        "dataset total_steps -1",
        lambda r: ["demos", "show", dataset(r, metadata=lambda m: m.update(total_steps=-1))],
    ),
    Probe(
        "file",
        "dataset teachrl_format 0",
        lambda r: ["demos", "show", dataset(r, metadata=lambda m: m.update(teachrl_format=0))],
    ),
    Probe(
        "file",
        "dataset meta not JSON",
        lambda r: ["demos", "show", dataset(r, metadata=lambda m: m.update(teachrl_meta="{oops"))],
    ),
    Probe(
        "file",
        "dataset half an HDF5 file",
        lambda r: ["demos", "show", dataset(r, raw=lambda b: b[: len(b) // 2])],
    ),
    Probe(
        "file",
        "dataset observations 1-D",
        lambda r: [
            "learn",
            "--out",
            str(r / "n.json"),
            "--demos-from",
            dataset(
                r, episode=lambda g: swap(g, "observations", np.asarray(g["observations"])[:, 0])
            ),
        ],
    ),
    Probe(
        "file",
        "dataset NaN action",
        lambda r: [
            "demos",
            "show",
            dataset(r, episode=lambda g: g["actions"].__setitem__((0, 1), np.nan)),
        ],
    ),
    Probe(
        "file",
        "dataset time runs backwards",
        lambda r: [
            "demos",
            "show",
            dataset(
                r, episode=lambda g: swap(g["infos"], "time", np.asarray(g["infos"]["time"])[::-1])
            ),
        ],
    ),
    Probe(
        "file",
        "experiment.json a list",
        lambda r: resume_experiment(r, "[1, 2]"),
    ),
    Probe(
        "file",
        "experiment.json wall_s text",
        lambda r: resume_experiment(r, json.dumps({"identity": {}, "sessions": [{"wall_s": "x"}]})),
    ),
    Probe(
        "file",
        "experiment.json binary",
        lambda r: resume_experiment(r, b"\x89PNG\r\n\x1a\n\x00\x00"),
    ),
    Probe(
        "file",
        "speaker profile empty",
        lambda r: ["hear", str(r / "quiet.wav"), "--speaker", write(r, "empty.npz", b"")],
    ),
    Probe(
        "file",
        "speaker profile text",
        lambda r: [
            "hear",
            str(r / "quiet.wav"),
            "--speaker",
            write(r, "bob.npz", "occupancy = 3\n"),
        ],
    ),
    # output paths
    Probe("path", "learn --out /dev/null", lambda r: ["learn", "--out", "/dev/null"]),
    Probe("path", "learn --out /proc/1/x.json", lambda r: ["learn", "--out", "/proc/1/x.json"]),
    Probe("path", "learn --out under /sys", lambda r: ["learn", "--out", "/sys/teachrl/p.json"]),
    Probe("path", "teach --out a directory", lambda r: ["teach", "--out", str(r)]),
    Probe(
        "path",
        "evaluate --video /dev/full",
        lambda r: ["evaluate", "--policy", str(r / "policy.json"), "--video", "/dev/full"],
    ),
    Probe("path", "demos make --out /dev/null", lambda r: ["demos", "make", "--out", "/dev/null"]),
    Probe(
        "path",
        "experiment --out /dev/null",
        lambda r: ["experiment", "paper", "--out", "/dev/null"],
    ),
    Probe(
        "path",
        "demos import --out ''",
        lambda r: ["demos", "import", write(r, "m.csv", "time,hand_x\n"), "--out", ""],
    ),
    # usage
    Probe("usage", "learn --ou", lambda r: ["learn", "--ou", "p.json"]),
    Probe("usage", "demos mak", lambda r: ["demos", "mak"]),
    Probe("usage", "experiment paper --rep 3", lambda r: ["experiment", "paper", "--rep", "3"]),
    Probe("usage", "evaluate --policy (no value)", lambda r: ["evaluate", "--policy"]),
    Probe("usage", "learn --seed 1.5", learn("--seed", "1.5")),
    Probe("usage", "sessions show abc", lambda r: ["sessions", "show", "abc"]),
    Probe("usage", "policy show (no file)", lambda r: ["policy", "show"]),
    Probe("usage", "learn --blend=maybe", learn("--blend=maybe")),
    # stdin
    Probe("stdin", "teach from a pipe", lambda r: ["teach", "--episodes", "1"], "good\n"),
    Probe(
        "stdin",
        "demos record from a file",
        lambda r: ["demos", "record", "--out", str(r / "d")],
        "w\nw\n",
    ),
    Probe("stdin", "learn --teacher keyboard, piped", learn("--teacher", "keyboard", *FB), "ok\n"),
]


def snapshot(root: Path) -> dict[str, str]:
    return {
        str(p): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.name.endswith(("-wal", "-shm", ".lock"))
    }


def attempt(probe: Probe, root: Path) -> Outcome:
    args = [*PYTHON, *probe.args(root)]
    before = snapshot(root)
    start = time.monotonic()
    try:
        result = subprocess.run(
            args,
            cwd=root,
            input=probe.stdin if probe.stdin is not None else None,
            stdin=subprocess.DEVNULL if probe.stdin is None else None,
            capture_output=True,
            text=True,
            timeout=LIMIT,
        )
        code: int | None = result.returncode
        err = result.stderr
    except subprocess.TimeoutExpired as exc:
        code = None
        err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
    seconds = time.monotonic() - start
    # The probe's own broken file is part of "before": only files it did not make count.
    return Outcome(probe, code, err, seconds, snapshot(root) != before)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="print every probe")
    options = parser.parse_args()
    outcomes = []
    with tempfile.TemporaryDirectory(prefix="teachrl-probe-") as tmp:
        root = Path(tmp)
        setup(root)
        for probe in PROBES:
            outcome = attempt(probe, root)
            outcomes.append(outcome)
            if options.verbose or not outcome.ok:
                mark = "ok  " if outcome.ok else "FAIL"
                first = outcome.lines[0][:110] if outcome.lines else "(nothing on stderr)"
                print(f"{mark} [{probe.kind}] {probe.name}: exit {outcome.code}: {first}")
    kinds = sorted({o.probe.kind for o in outcomes})
    print(
        f"\n{'class':<8} {'probes':>6} {'traceback':>9} {'hang':>5} {'exit!=2':>8} "
        f"{'not 1 line':>10} {'files changed':>13}"
    )
    for kind in [*kinds, "all"]:
        group = [o for o in outcomes if kind in ("all", o.probe.kind)]
        print(
            f"{kind:<8} {len(group):>6} {sum(o.traceback for o in group):>9} "
            f"{sum(o.hung for o in group):>5} "
            f"{sum(o.code != 2 and not o.hung for o in group):>8} "
            f"{sum(not o.one_line for o in group):>10} {sum(o.changed for o in group):>13}"
        )
    slowest = max(outcomes, key=lambda o: o.seconds)
    print(f"slowest probe: {slowest.probe.name} ({slowest.seconds:.1f} s)")


if __name__ == "__main__":
    main()
