"""Learning a task under one of the paper's conditions: demonstrations, RL, simulation, feedback.

:func:`learn` is the plain function behind ``teachrl learn`` and the experiments: it seeds the
Q-table from demonstrations (when the condition has them), then runs real episodes on the robot
environment, with practice in the cheap simulator before the first and between them and a
teacher's feedback during them, as the condition says.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.core.demonstrations import Trace, tried_episodes
from teachrl.core.qtable import QTable
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.session.conditions import Condition, get_condition, make_learner
from teachrl.session.loop import (
    LEARNING_LOOP,
    EpisodeReport,
    LoopConfig,
    StepReport,
    TeachingSession,
)
from teachrl.tasks import Task, get_task, make_env
from teachrl.tasks.base import scripted_demonstrations
from teachrl.teachers.protocol import TEACHING_SPEED, FeedbackSource


@dataclass(frozen=True)
class LearnConfig:
    """What ``teachrl learn`` does."""

    task: str = "pickplace"
    """Task name (see ``teachrl.tasks.TASKS``)."""
    env: str | None = None
    """Environment the robot learns on (pick-and-place: ``kinematic`` or ``fetch``; navigation:
    ``irsim`` or ``practice``); None: the task's default."""
    task_options: dict[str, Any] = field(default_factory=dict)
    """Options of the task (navigation: ``{"rooms": "plain"}``); its demonstrations, practice
    and robot environments all follow them."""
    condition: str = "hd-rl"
    """A name of :data:`teachrl.session.conditions.CONDITIONS`: the paper's rl, hd-rl,
    hd-rl-fb, hd-s-rl, hd-s-rl-fb, rl-fb; tamer or coach for comparison."""
    demos: int = 5
    """Number of scripted (noisy, non-expert) demonstrations, when the condition uses them."""
    demos_from: Path | None = None
    """A saved demonstration dataset or motion-capture CSV instead of the scripted demonstrator."""
    episodes: int = 100
    """Real episodes on the robot environment."""
    seed: int = 0
    """Seed of everything random in the run."""
    rq: RQConfig = field(default_factory=RQConfig)
    """rQ-learning hyper-parameters."""
    loop: LoopConfig = LEARNING_LOOP
    """Unknown-state and feedback handling (that of the experiment's runs)."""
    teacher: str | None = None
    """Teacher for the feedback conditions (default ``simulated``); also allowed on others."""
    teacher_options: dict[str, Any] = field(default_factory=dict)
    """Options for the teacher's config (e.g. ``{"misrecognition": 0.4}``)."""
    teaching_speed: float = TEACHING_SPEED
    """The robot clock (:attr:`LoopConfig.speed`): the fraction of the simulator's speed at
    which the robot moves on the robot, in every condition, with or without a teacher. A
    teacher's times (reaction, credit window, answers) are a person's seconds on that clock.
    1 would have a person watch the simulated arm at its own, unrealistic pace."""
    simulation_seconds: float = 4.0
    """Practice per real episode in the simulator, in seconds of simulated robot time."""
    practice_first: float | None = None
    """Practice in the simulator after the demonstrations and before the first real episode, in
    seconds of simulated robot time (the simulation conditions only; as off the robot clock as
    the practice between episodes); None: the task's own (:attr:`Task.practice_first`)."""
    simulation_clock: str = "robot"
    """``robot``: practise for that much simulated robot time; ``wall``: that much wall time."""
    env_options: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for the robot environment."""
    snapshot_every: int = 0
    """Keep a copy of the policy before the first real episode and after every this many (and
    the last), so that convergence can be judged on the policy alone; 0 keeps none."""

    def __post_init__(self) -> None:
        get_condition(self.condition)  # raises a UserError naming the choices
        if self.snapshot_every < 0:
            raise ValueError("snapshot_every must be >= 0")
        if self.episodes < 0 or self.demos < 0:
            raise ValueError("episodes and demos must be >= 0")
        if self.seed < 0:  # numpy's own message would not name it
            raise ValueError(f"seed must be >= 0, not {self.seed}")
        if not 0 < self.teaching_speed <= 100:
            raise ValueError("teaching_speed must be in (0, 100]")
        if self.simulation_seconds < 0 or (self.practice_first or 0) < 0:
            raise ValueError("simulation_seconds and practice_first must be >= 0")
        if self.simulation_clock not in ("robot", "wall"):
            raise ValueError("simulation_clock must be 'robot' or 'wall'")


@dataclass(frozen=True)
class Snapshot:
    """The policy as it was after ``episode`` real episodes (0: before the first)."""

    episode: int
    robot_time: float
    """Robot time of the real episodes up to it, waits included."""
    waiting_time: float
    """The part of ``robot_time`` the robot stood still for its teacher."""
    table: QTable


@dataclass
class LearnResult:
    """What a learning run produced."""

    learner: RQLearner
    task: Task
    condition: Condition
    episodes: list[EpisodeReport]
    demonstrations: list[Trace]
    demo_time: float
    """Seconds the demonstrations took (their own timestamps)."""
    simulation_time: float = 0.0
    """Simulated robot seconds of interleaved practice."""
    simulation_wall: float = 0.0
    """Wall seconds spent practising."""
    simulation_episodes: int = 0
    first_practice_time: float = 0.0
    """The part of ``simulation_time`` practised before the first real episode."""
    first_practice_wall: float = 0.0
    """The part of ``simulation_wall`` spent on it."""
    wall_time: float = 0.0
    snapshots: list[Snapshot] = field(default_factory=list)
    """Copies of the policy along the run (``LearnConfig.snapshot_every``)."""

    def snapshot(self) -> None:
        """Keep a copy of the policy as it is now."""
        self.snapshots.append(
            Snapshot(
                len(self.episodes),
                float(sum(e.robot_time for e in self.episodes)),
                float(sum(e.waiting_time for e in self.episodes)),
                self.learner.table.copy(),
            )
        )


def load_or_make_demonstrations(
    task: Task, count: int, rng: np.random.Generator, source: Path | None = None
) -> list[Trace]:
    """Demonstrations from ``source`` (a dataset or CSV), or ``count`` scripted ones (the task's
    demonstrator, on its simulator)."""
    if source is not None:
        from teachrl.storage.datasets import load_demonstrations

        return load_demonstrations(source, task.name)
    if count == 0:  # none asked for (--demos 0): a task needs no demonstrator for that
        return []
    env = make_env(task, task.simulator)
    try:
        return scripted_demonstrations(task, env, count, rng)
    finally:
        env.close()


def starting_learner(
    task: Task,
    rq: RQConfig,
    rng: np.random.Generator,
    policy: Path | None = None,
    demos: int = 0,
    demos_from: Path | None = None,
    kind: str = "rq",
) -> RQLearner:
    """The robot's knowledge before a live session: a saved ``policy``, else a table seeded from
    demonstrations (``demos_from``, or ``demos`` scripted ones), else nothing; learned on by
    the learner ``kind`` names (:func:`teachrl.session.conditions.make_learner`)."""
    if policy is not None:
        from teachrl.storage.policies import load_policy

        table, _ = load_policy(policy, task)
        return make_learner(kind, rq, table)
    learner = make_learner(kind, rq)
    if demos or demos_from is not None:
        traces = load_or_make_demonstrations(task, demos, rng, demos_from)
        learner.seed_from_demonstrations(tried_episodes(traces, task, rq.gamma))
    return learner


def make_teacher(
    name: str, task: Task, rng: np.random.Generator, options: dict[str, Any]
) -> FeedbackSource:
    """A teacher from the registry in :mod:`teachrl.teachers`."""
    from teachrl.teachers import make_teacher as build

    return build(name, task, rng, options)


def practice(
    session: TeachingSession, budget: float, clock: str = "robot"
) -> tuple[float, float, int]:
    """Simulated practice: learn in the simulator for ``budget`` seconds.

    Returns (simulated robot seconds, wall seconds, episodes). An episode in progress when the
    budget runs out is finished, so the table never learns from a cut-off episode.
    """
    start = wallclock.perf_counter()
    robot = 0.0
    count = 0
    while True:
        spent = robot if clock == "robot" else wallclock.perf_counter() - start
        if spent >= budget:
            break
        report = session.run_episode(learn=True)
        robot += report.robot_time
        count += 1
    return robot, wallclock.perf_counter() - start, count


def run_teacher(config: LearnConfig) -> str | None:
    """The teacher a run has: ``config.teacher``, else the simulated one for a condition with
    feedback, else none."""
    return config.teacher or ("simulated" if get_condition(config.condition).feedback else None)


def first_practice(config: LearnConfig, task: Task) -> float:
    """Simulated robot seconds of practice before the first real episode of ``config``."""
    if not get_condition(config.condition).simulation:
        return 0.0
    return task.practice_first if config.practice_first is None else config.practice_first


def learn(
    config: LearnConfig,
    on_episode: Callable[[EpisodeReport], None] | None = None,
    demonstrations: Sequence[Trace] | None = None,
    on_step: Callable[[StepReport], None] | None = None,
    teacher: FeedbackSource | None = None,
    learner: RQLearner | None = None,
    on_begin: Callable[[LearnResult], None] | None = None,
) -> LearnResult:
    """Learn ``config.task`` under ``config.condition``; see :class:`LearnConfig`.

    Args:
        config: what to do.
        on_episode: called after every real episode (progress bars, session records).
        demonstrations: traces to use instead of loading or making them.
        on_step: called after every step of a real episode (session records, live views).
        teacher: a ready teacher (keyboard, speech) instead of one built from ``config.teacher``.
        learner: the learner to train (the caller keeps it, to save what was learned if the run
            is interrupted); one whose table is not empty (a resumed policy) already holds its
            demonstrations and is not seeded with them again.
        on_begin: called with the run's result once its demonstrations are in, before the
            first episode; it fills as the run goes (checkpoints read it).
    """
    start = wallclock.perf_counter()
    condition = get_condition(config.condition)
    task = get_task(config.task, **config.task_options)
    seeds = np.random.SeedSequence(config.seed).spawn(4)
    demo_rng, learn_rng, sim_rng, teacher_rng = (np.random.default_rng(s) for s in seeds)
    resumed = learner is not None and len(learner.table) > 0
    learner = learner if learner is not None else make_learner(condition.learner, config.rq)
    traces: list[Trace] = []
    if condition.demonstrations and not resumed:
        traces = (
            list(demonstrations)
            if demonstrations is not None
            else load_or_make_demonstrations(task, config.demos, demo_rng, config.demos_from)
        )
        learner.seed_from_demonstrations(tried_episodes(traces, task, config.rq.gamma))
    teacher_name = run_teacher(config)
    if teacher is None and teacher_name:
        teacher = make_teacher(teacher_name, task, teacher_rng, dict(config.teacher_options))
    # One robot clock for every condition: the robot moves at the teaching speed whether or not
    # a teacher watches, and practice in the simulator stays off that clock.
    loop = replace(config.loop, speed=config.teaching_speed)
    env = make_env(task, config.env, **config.env_options)
    sim_session = None
    if condition.simulation:
        sim_env = make_env(task, task.simulator)
        sim_session = TeachingSession(task, sim_env, learner, sim_rng, None, config.loop)
    session = TeachingSession(task, env, learner, learn_rng, teacher, loop, on_step=on_step)
    result = LearnResult(learner, task, condition, [], traces, sum(t.duration for t in traces))
    if on_begin is not None:
        on_begin(result)
    every = config.snapshot_every

    def practise(budget: float, clock: str = config.simulation_clock) -> tuple[float, float]:
        if sim_session is None or budget <= 0:
            return 0.0, 0.0
        robot, wall, count = practice(sim_session, budget, clock)
        result.simulation_time += robot
        result.simulation_wall += wall
        result.simulation_episodes += count
        return robot, wall

    try:
        if not resumed:
            # Before the teacher listens, and always on the simulated robot's clock: its budget
            # is simulated seconds whatever the clock of the practice between episodes.
            first = practise(first_practice(config, task), "robot")
            result.first_practice_time, result.first_practice_wall = first
        if teacher is not None:
            teacher.open()
        if every:
            result.snapshot()  # after the first practice: the policy the first episode starts with
        for n in range(1, config.episodes + 1):
            report = session.run_episode(learn=True)
            result.episodes.append(report)
            practise(config.simulation_seconds)
            if every and (n % every == 0 or n == config.episodes):
                result.snapshot()  # after the practice: the policy the next episode starts with
            if on_episode is not None:
                on_episode(report)
    finally:
        if teacher is not None:
            teacher.close()
        env.close()
        if sim_session is not None:
            sim_session.env.close()
    result.wall_time = wallclock.perf_counter() - start
    return result
