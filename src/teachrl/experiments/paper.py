"""The paper's experiment (section 4): four conditions, repeated, each final policy tested.

A *repetition* is one learning run (:func:`teachrl.session.training.learn`) under one condition,
the scores of its policy snapshots on held-out tasks (:func:`teachrl.session.evaluation
.score_snapshots`, which decide its convergence: :mod:`teachrl.experiments.metrics`), and one
evaluation (:func:`teachrl.session.evaluation.evaluate`) of its final greedy policy on
``test_episodes`` random tasks; both task sets come from seed streams that training never uses.
Every condition runs the same number of real episodes, timed on the one robot clock.
:func:`run_repetition` does one and returns a JSON-ready record of every episode; the runner
(:mod:`teachrl.experiments.runner`) schedules them on a backend and keeps them on disk, and the
report (:mod:`teachrl.experiments.report`) turns the records into Figure 5, Table 2 and the rest.

Repetition ``i`` of every condition uses the same seed (the ``i``-th child of
``numpy.random.SeedSequence(seed)``): the same demonstrations and the same test tasks, so the
conditions are compared pairwise while the repetitions are independent of one another.
"""

from __future__ import annotations

import dataclasses
import functools
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.errors import UserError, at_least
from teachrl.experiments.metrics import SNAPSHOT_EVERY, SNAPSHOT_TASKS, THRESHOLD
from teachrl.experiments.records import (
    EpisodeRecord,
    RepetitionRecord,
    SnapshotRecord,
    TestRecord,
)
from teachrl.session.conditions import CONDITIONS, Condition
from teachrl.session.loop import LEARNING_LOOP, LoopConfig

PAPER_CONDITIONS = ("rl", "hd-rl", "hd-s-rl", "hd-s-rl-fb")
"""The paper's four conditions, in Figure 5's order."""
ANALYSIS_CONDITIONS = ("rl-fb", "hd-rl-fb")
"""Conditions run only for the intervention analysis (not in Figure 5 or Table 2)."""
DEFAULT_CONDITIONS = (*PAPER_CONDITIONS, "rl-fb")
"""What ``teachrl experiment paper`` runs: the four, and RL + FB for the intervention analysis."""
EXPERIMENT_CONDITIONS: dict[str, Condition] = {
    name: CONDITIONS[name] for name in (*PAPER_CONDITIONS, *ANALYSIS_CONDITIONS)
}
"""Every condition the experiment can run, in the order its reports list them (the conditions
themselves are :data:`teachrl.session.conditions.CONDITIONS`)."""

DEFAULT_EPISODES = 200
"""Real episodes per repetition, the same for every condition: convergence ("every later
snapshot reaches the threshold") then means the same for all, and RL from scratch has room to
converge."""


@dataclass(frozen=True)
class PaperConfig:
    """What ``teachrl experiment paper`` does."""

    out: Path = Path("runs/paper")
    """Directory of the experiment: ``reps/`` (one file per finished repetition) and the report."""
    env: str | None = None
    """Environment the robot learns and is tested on; None: the one that stands for the task's
    robot (:attr:`Task.robot`; pick-and-place: ``fetch``, MuJoCo, or ``kinematic``;
    navigation: ``irsim`` or ``practice``)."""
    task: str = "pickplace"
    """The task (see ``teachrl.tasks.TASKS``)."""
    task_options: dict[str, Any] = field(default_factory=dict)
    """Options of the task (navigation: ``{"rooms": "plain"}``), for learning and the test."""
    reps: int = 12
    """Repetitions of every condition (the paper: 12)."""
    seed: int = 0
    """Seed of the whole experiment; repetition ``i`` uses the ``i``-th child of its
    ``SeedSequence``."""
    conditions: tuple[str, ...] = DEFAULT_CONDITIONS
    """Conditions to run (names in :data:`EXPERIMENT_CONDITIONS`)."""
    episodes: int = DEFAULT_EPISODES
    """Real episodes per repetition of every condition."""
    demos: int = 5
    """Scripted (noisy, non-expert) demonstrations per repetition."""
    simulation_seconds: float = 4.0
    """Interleaved simulation after every real episode, in simulated robot seconds."""
    practice_first: float | None = None
    """Simulation after the demonstrations, before the first real episode (simulated robot s);
    None: the task's own."""
    test_episodes: int = 100
    """Random tasks each final policy is tested on (the paper: 100)."""
    window: int = 20
    """Episodes in the moving success rate of the training curves (not convergence)."""
    threshold: float = THRESHOLD
    """Success on held-out tasks that every later policy snapshot must reach for convergence."""
    snapshot_every: int = SNAPSHOT_EVERY
    """Real episodes between policy snapshots."""
    snapshot_tasks: int = SNAPSHOT_TASKS
    """Held-out tasks every snapshot is scored on (the same for all snapshots of a repetition)."""
    teacher_options: dict[str, Any] = field(default_factory=dict)
    """Options of the simulated teacher in the feedback conditions."""
    ask: str = LEARNING_LOOP.ask
    """Which unseen r-states the robot asks its teacher about (:attr:`LoopConfig.ask`): only
    those no learned rule covers (``unseen``: every one, the paper's; each answer costs the
    robot a person's decision time on the robot clock)."""
    command_margin: float = LEARNING_LOOP.command_margin
    """How strongly a command is taken as the teacher's preference
    (:attr:`LoopConfig.command_margin`; 0: executed and counted as shown, the paper's)."""
    rule_escape: bool = LoopConfig.rule_escape
    """In the held-out evaluations, a generalized rule that gets the robot nowhere is given up
    for the next (:attr:`LoopConfig.rule_escape`; off: repeated until the time limit)."""
    loop_escape: int = LoopConfig.loop_escape
    """In the held-out evaluations, entries into one r-state before the policy tries its
    next-best r-action there (:attr:`LoopConfig.loop_escape`; 0: never)."""
    backend: str = "local"
    """Where repetitions run: ``local`` (a process pool) or ``ray`` (a Ray cluster)."""
    address: str | None = None
    """Ray cluster address (``ray`` backend; default: start a local Ray instance)."""
    workers: int = 2
    """Repetitions run at once (local pool size; CPUs of a local Ray instance)."""

    def __post_init__(self) -> None:
        if not isinstance(self.out, Path):  # a str from Python, as LearnConfig takes
            object.__setattr__(self, "out", Path(self.out))
        if self.env is None:  # the task's robot: a user's task has no "fetch"
            from teachrl.tasks import get_task  # lazily, as first_practice: tasks import much

            robot = get_task(self.task, **self.task_options).robot
            object.__setattr__(self, "env", robot)
        for name in ("reps", "episodes", "snapshot_every", "snapshot_tasks"):
            at_least(name, getattr(self, name), 1)
        self.loop_config()  # raises on a bad ask or command_margin
        at_least("demos", self.demos, 1)
        at_least("simulation_seconds", self.simulation_seconds, 0)
        at_least("practice_first", self.practice_first or 0, 0)
        at_least("test_episodes", self.test_episodes, 1)
        if self.window < 1 or not 0 < self.threshold <= 1:
            raise ValueError("window must be >= 1 and threshold in (0, 1]")
        at_least("workers", self.workers, 1)
        if not self.conditions:
            raise ValueError("conditions must not be empty")
        for name in self.conditions:
            if name not in EXPERIMENT_CONDITIONS:
                raise UserError(
                    f"unknown condition {name!r}; choose from {', '.join(EXPERIMENT_CONDITIONS)}"
                )
        if len(set(self.conditions)) != len(self.conditions):
            raise ValueError("conditions must not repeat")
        if self.address and self.backend != "ray":  # it would run here, ignoring the cluster
            raise UserError(
                f"--address {self.address} is a Ray cluster's: add --backend ray, or leave "
                "--address out to run here"
            )

    def loop_config(self) -> LoopConfig:
        """The teaching loop's settings every repetition learns with."""
        return LoopConfig(
            ask=self.ask,
            command_margin=self.command_margin,
            rule_escape=self.rule_escape,
            loop_escape=self.loop_escape,
        )

    def first_practice(self) -> float:
        """The practice before the first real episode, in simulated robot seconds: the
        config's, else the task's own."""
        if self.practice_first is not None:
            return float(self.practice_first)
        from teachrl.tasks import get_task

        return float(get_task(self.task, **self.task_options).practice_first)

    def identity(self) -> dict[str, Any]:
        """The fields that decide the results (everything but where and how it runs, and how
        many repetitions): a resumed experiment must agree on all of them. The practice before
        the first episode is the number used, not "the task's own", whose value may change."""
        skip = {"out", "backend", "address", "workers", "reps"}
        fields = {
            f.name: _plain(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in skip
        }
        from teachrl.tasks import option_files

        files = option_files(self.task_options)  # a room file edited is another experiment
        return {
            **fields,
            "practice_first": self.first_practice(),
            **({"task_files": files} if files else {}),
        }

    def comparable(self, key: str, value: Any) -> Any:
        """A recorded setting as it decides the results, for comparing a resumed run's with
        the recorded one's: conditions in the paper's order (they always run in it), and the
        simulated teacher's options resolved (``max-answer=4`` is ``max_answer=4``, and a
        default given is the default). Applied to both sides, so older records compare too."""
        if key == "conditions" and isinstance(value, list):
            order = list(EXPERIMENT_CONDITIONS)
            return sorted(value, key=lambda c: order.index(c) if c in order else len(order))
        if key == "task_options":  # --rooms plain is the run without --rooms
            from teachrl.tasks import plain_options

            return plain_options(self.task, value)
        if key == "teacher_options" and isinstance(value, dict):
            from teachrl.teachers.simulated import resolved_options

            try:
                return _plain(resolved_options(value))
            except UserError:  # a record edited by hand: compared as it is
                return value
        return value


def _plain(value: Any) -> Any:
    """``value`` as JSON would give it back (tuples as lists, paths as strings)."""
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, Path):
        return str(value)
    return value


def repetition_seed(seed: int, rep: int) -> int:
    """The seed of repetition ``rep``: the ``rep``-th child of ``SeedSequence(seed)``.

    A child does not depend on how many are spawned, so adding repetitions keeps the old ones.

    >>> repetition_seed(0, 3) == repetition_seed(0, 3) != repetition_seed(0, 4)
    True
    """
    child = np.random.SeedSequence(seed).spawn(rep + 1)[rep]
    return int(child.generate_state(1)[0])


def repetition_name(condition: str, rep: int) -> str:
    """The file stem of one repetition (``hd-s-rl-fb-03``)."""
    return f"{condition}-{rep:02d}"


def run_repetition(config: PaperConfig, condition: str, rep: int) -> RepetitionRecord:
    """Learn under ``condition`` with repetition ``rep``'s seed, then test the final policy.

    Returns the repetition's record: every real episode's accumulated reward, task reward, robot
    time (waits included), wall time, steps, outcome and interventions by kind; the policy
    snapshots' scores; the demonstration and simulation times; the test (success / incomplete /
    failed on ``config.test_episodes`` unseen tasks); and the final policy. Everything but the
    wall times is a function of the config alone.
    """
    from teachrl.session.evaluation import EvaluateConfig, evaluate, score_snapshots
    from teachrl.session.training import LearnConfig, learn
    from teachrl.storage.policies import policy_document

    code = code_version()  # now, before a moving checkout can say otherwise
    start = wallclock.perf_counter()
    cpu = wallclock.process_time()
    seed = repetition_seed(config.seed, rep)
    learn_config = LearnConfig(
        task=config.task,
        task_options=dict(config.task_options),
        env=config.env,
        condition=condition,
        demos=config.demos,
        episodes=config.episodes,
        seed=seed,
        teacher_options=dict(config.teacher_options),
        simulation_seconds=config.simulation_seconds,
        practice_first=config.first_practice(),
        simulation_clock="robot",  # wall-clock practice would make results depend on the machine
        snapshot_every=config.snapshot_every,
        loop=config.loop_config(),
    )
    result = learn(learn_config)
    learn_wall = wallclock.perf_counter() - start

    def held_out(episodes: int) -> EvaluateConfig:
        """``episodes`` tasks of the repetition's evaluation stream, which training never draws."""
        return EvaluateConfig(
            env=config.env,
            episodes=episodes,
            seed=seed,
            env_options=dict(config.task_options),
            rule_escape=config.rule_escape,
            loop_escape=config.loop_escape,
        )

    snapshots = score_snapshots(result.snapshots, result.task, held_out(config.snapshot_tasks))
    test = evaluate(result.learner.table, result.task, held_out(config.test_episodes))
    meta = {"condition": condition, "rep": rep, "seed": seed, "env": config.env}
    return RepetitionRecord(
        condition=condition,
        rep=rep,
        seed=seed,
        env=config.env,
        episodes=[EpisodeRecord.of(e) for e in result.episodes],
        demonstrations=len(result.demonstrations),
        demo_time=result.demo_time,
        simulation_time=result.simulation_time,
        simulation_wall=result.simulation_wall,
        simulation_episodes=result.simulation_episodes,
        first_practice_time=result.first_practice_time,
        first_practice_wall=result.first_practice_wall,
        snapshots=[SnapshotRecord.from_dict(s) for s in snapshots],
        rstates=len(result.learner.table),
        test=TestRecord.from_dict(test.to_dict()),
        learn_wall=learn_wall,
        wall_time=wallclock.perf_counter() - start,
        # CPU seconds too: on a shared machine the wall time says more about the neighbours.
        cpu_time=wallclock.process_time() - cpu,
        code=code,
        policy=policy_document(result.learner.table, result.task, meta),
    )


def code_version() -> dict[str, Any]:
    """The teachrl commit the report was made with (and whether the tree had changes), so
    numbers from a learner being tuned can be traced; empty outside a git checkout.

    A process keeps its first answer: it runs the code it imported, and a checkout that moves
    on while a long run goes on (commits landing beside it) does not change that code. Asked
    afresh at every record, as it once was, one published run named nine versions. A worker
    asks when it starts a job (:func:`run_repetition`, the peers' ``Recorder``)."""
    return dict(_first_code_version())


@functools.cache
def _first_code_version() -> dict[str, Any]:
    import subprocess

    root = Path(__file__).resolve().parents[3]
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return {}
    if head.returncode != 0:
        return {}
    return {"commit": head.stdout.strip(), "dirty": bool(dirty.stdout.strip())}


WALL_FIELDS = (
    "wall_time",
    "learn_wall",
    "simulation_wall",
    "first_practice_wall",
    "cpu_time",
    "code",
)
"""Fields of a record that depend on the machine (and checkout), not the seed."""


def deterministic_part(record: RepetitionRecord) -> dict[str, Any]:
    """A record without its wall times and dates: what must agree between two runs of it."""
    out = {k: v for k, v in record.to_dict().items() if k not in WALL_FIELDS}
    out["episodes"] = [{k: v for k, v in e.items() if k != "wall_time"} for e in out["episodes"]]
    if "policy" in out:
        policy = dict(out["policy"])
        policy["meta"] = {k: v for k, v in policy["meta"].items() if k not in ("date",)}
        out["policy"] = policy
    return out
