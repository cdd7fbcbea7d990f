"""Evaluating a learned policy as the paper does: 100 random tasks, success / incomplete / failed.

Evaluation runs the greedy policy without learning. Its tasks come from a seed stream that no
training run draws from (the evaluation tag below), so a policy is never scored on the tasks it
learned on, even when the same ``--seed`` is passed to both.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teachrl.core.qtable import QTable
from teachrl.core.rq import RQConfig
from teachrl.errors import UserError, at_least
from teachrl.session.conditions import LEARNER_KINDS, make_learner
from teachrl.session.loop import EpisodeReport, LoopConfig, TeachingSession
from teachrl.session.replay import ReplayEnv
from teachrl.session.training import Snapshot
from teachrl.storage.policies import check_table
from teachrl.tasks import Task, make_env

EVALUATION_TAG = 0xE7A1
"""Mixed into the seed of evaluation tasks; training seeds never include it."""

NOISE_TAG = 0x401E
"""Mixed, with :data:`EVALUATION_TAG`, into the seed of an evaluation task's primitive noise."""


@dataclass(frozen=True)
class EvaluateConfig:
    """What ``teachrl evaluate`` does."""

    env: str | None = None
    """Environment to evaluate on (None: the task's default)."""
    episodes: int = 100
    """Number of random tasks."""
    seed: int = 0
    """Seed of the random tasks (drawn from the evaluation stream)."""
    env_options: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for the environment."""
    rule_escape: bool = LoopConfig.rule_escape
    """Give up a generalized rule that gets the robot nowhere (:attr:`LoopConfig.rule_escape`)."""
    loop_escape: int = LoopConfig.loop_escape
    """Entries into one r-state before the policy tries its next-best r-action there
    (:attr:`LoopConfig.loop_escape`; 0: never)."""

    stand_escape: bool = LoopConfig.stand_escape
    """Give up a learned r-action that left the robot standing (:attr:`LoopConfig.stand_escape`)."""
    learner: str = "rq"
    """Whose greedy choice acts on the table: ``rq`` (rQ-learning's), or that of the learner a
    condition names (:attr:`teachrl.session.conditions.Condition.learner`: TAMER and COACH
    break ties at random)."""

    def __post_init__(self) -> None:
        at_least("episodes", self.episodes, 1)
        if self.learner not in LEARNER_KINDS:
            raise UserError(
                f"unknown learner {self.learner!r}; choose from {', '.join(LEARNER_KINDS)}"
            )
        self.loop_config()  # raises on a bad escape setting

    def loop_config(self) -> LoopConfig:
        """The teaching loop's settings the policy is tested with: greedy, asking no one."""
        return LoopConfig(
            ask_when_unknown=False,
            rule_escape=self.rule_escape,
            loop_escape=self.loop_escape,
            stand_escape=self.stand_escape,
        )


@dataclass
class Evaluation:
    """The scores of a policy on random tasks."""

    episodes: int
    success: float
    incomplete: float
    failed: float
    mean_steps: float
    mean_robot_time: float
    """Robot seconds per episode at the simulator's full speed: a test is no teaching, so no
    one watches it slowed down (the learning runs' clock, at the teaching speed, is four times
    this for the same motion)."""
    reports: list[EpisodeReport]

    def to_dict(self) -> dict[str, Any]:
        """The JSON object ``teachrl evaluate --json`` prints (rates and means to 6 decimals:
        1.76, not 1.7599999999999998)."""
        return {
            "episodes": self.episodes,
            "success": round(self.success, 6),
            "incomplete": round(self.incomplete, 6),
            "failed": round(self.failed, 6),
            "mean_steps": round(self.mean_steps, 6),
            "mean_robot_time": round(self.mean_robot_time, 6),
        }


SNAPSHOT_STREAM = 1
"""The evaluation stream of the tasks that judge a learning run's policy snapshots: apart from
the final test's tasks (stream 0), and like them never drawn by training."""


def evaluation_seeds(seed: int, count: int, stream: int = 0) -> list[int]:
    """The reset seeds of ``count`` evaluation tasks (``stream`` 0: the final test)."""
    entropy = [EVALUATION_TAG, seed] if stream == 0 else [EVALUATION_TAG, seed, stream, 0]
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    return [int(s) for s in rng.integers(2**31, size=count)]


def task_rng(seed: int, index: int) -> np.random.Generator:
    """The primitive noise of evaluation task ``index`` of a test seeded ``seed``: a stream of
    its own, so that a task plays the same whatever the tasks before it did (two policies that
    act alike on a task get the same episode there, which lets :func:`score_snapshots` replay
    it, :mod:`teachrl.session.replay`)."""
    return np.random.default_rng(np.random.SeedSequence([EVALUATION_TAG, seed, NOISE_TAG, index]))


def evaluate(
    table: QTable,
    task: Task,
    config: EvaluateConfig,
    on_episode: Callable[[EpisodeReport], None] | None = None,
    on_step: Callable[[TeachingSession], None] | None = None,
    stream: int = 0,
    env: Any = None,
) -> Evaluation:
    """Run the greedy policy of ``table`` on ``config.episodes`` random tasks of evaluation
    stream ``stream``; on ``env`` when given (left open), else on a new ``config.env``."""
    # A table of another task would time out everywhere and score 0%, silently: refused as a
    # policy file of it is (its atoms and r-actions named).
    check_table(table, task, "the policy evaluated")
    own_env = env is None
    if env is None:
        env = make_env(task, config.env, **config.env_options)
    learner = make_learner(config.learner, RQConfig(epsilon=0.0, explore_new=0.0), table)
    session = TeachingSession(
        task, env, learner, task_rng(config.seed, 0), None, config.loop_config()
    )
    reports = []
    try:
        for index, seed in enumerate(evaluation_seeds(config.seed, config.episodes, stream)):
            session.rng = task_rng(config.seed, index)
            session.begin(seed, learn=False, greedy=True)
            if on_step is not None:
                on_step(session)
            while not session.done:
                session.step()
                if on_step is not None:
                    on_step(session)
            report = session.report()
            reports.append(report)
            if on_episode is not None:
                on_episode(report)
    finally:
        if own_env:
            env.close()
    n = len(reports)
    return Evaluation(
        episodes=n,
        success=sum(r.outcome == "success" for r in reports) / n,
        incomplete=sum(r.outcome == "incomplete" for r in reports) / n,
        failed=sum(r.outcome == "failed" for r in reports) / n,
        mean_steps=float(np.mean([r.steps for r in reports])),
        mean_robot_time=float(np.mean([r.robot_time for r in reports])),
        reports=reports,
    )


def replayable(task: Task, config: EvaluateConfig) -> bool:
    """Whether the environment ``config`` names is one whose episodes :func:`score_snapshots`
    may replay (:attr:`Task.replayable`; a task without the attribute has none)."""
    return (config.env or task.default_env) in getattr(task, "replayable", ())


def score_snapshots(
    snapshots: Sequence[Snapshot],
    task: Task,
    config: EvaluateConfig,
    env: Any = None,
) -> list[dict[str, Any]]:
    """Every snapshot's greedy policy on the same ``config.episodes`` tasks (the snapshot
    stream), with no teacher: how good the policy itself was along the run. It costs no robot
    time: nothing is learned. One JSON-ready row per snapshot: its episode, robot time and
    waiting time, and its success / incomplete / failed shares.

    Where the environment is replayable, a task on which a snapshot sends the actions an earlier
    one sent is answered from memory (:class:`ReplayEnv`): the same rows, 1.7x faster on Fetch,
    2.2x on ir-sim (``benchmarks/bench_scoring.py``). ``env``, when given, is used as it is
    (replayed only if it is a :class:`ReplayEnv`) and left open."""
    own_env = env is None
    if env is None:
        env = make_env(task, config.env, **config.env_options)
        if replayable(task, config):
            env = ReplayEnv(env)
    rows = []
    try:
        for s in snapshots:
            score = evaluate(s.table, task, config, stream=SNAPSHOT_STREAM, env=env)
            rows.append(
                {
                    "episode": s.episode,
                    "robot_time": s.robot_time,
                    "waiting_time": s.waiting_time,
                    "success": score.success,
                    "incomplete": score.incomplete,
                    "failed": score.failed,
                }
            )
    finally:
        if own_env:
            env.close()
    return rows
