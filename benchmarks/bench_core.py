"""Benchmark: the learner's overhead per step and the kinematic simulator's speed.

Prints, in one run (absolute times drift on shared machines, so read them together):

- rQ-learner overhead per step, choose + update, in microseconds (target <= 20 us), measured on
  the r-states and r-actions of a real hd-rl run, with and without the generalization model;
- planning sweeps per episode (ms), the part of learning that runs between episodes;
- kinematic simulator steps per second, raw and through ``gymnasium.make`` (target >= 20,000).

Run: ``.venv/bin/python benchmarks/bench_core.py``
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from rich.console import Console
from rich.table import Table

import teachrl.tasks  # noqa: F401  (registers the env ids)
from teachrl.core.relational import Transition
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.session.loop import StepReport
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks.pickplace.kinematic import KinematicPickPlaceEnv


def learner_overhead(generalize: bool, repeats: int = 7) -> tuple[float, float]:
    """Best-of-``repeats`` microseconds per (choose + learn) and ms per between-episode plan.

    The transitions are those of a real hd-rl run, replayed through a copy of its table, so
    the dictionary sizes and row lengths are what learning sees.
    """
    steps: list[StepReport] = []
    config = LearnConfig(
        condition="hd-rl", demos=5, episodes=60, seed=0, rq=RQConfig(generalize=generalize)
    )
    result = learn(config, on_step=steps.append)
    transitions = [
        Transition(r.rstate, r.raction, r.reward_task, r.next_rstate, r.done)
        for r in steps
        if r.raction is not None
    ]
    rng = np.random.default_rng(0)
    per_step, per_plan = [], []
    for _ in range(repeats):
        learner = RQLearner(config.rq, result.learner.table.copy())
        learner.model = result.learner.model
        start = time.perf_counter()
        for t in transitions:
            learner.choose(t.rstate, rng)
            learner.learn(t)
        per_step.append((time.perf_counter() - start) / len(transitions) * 1e6)
        start = time.perf_counter()
        learner.plan()
        per_plan.append((time.perf_counter() - start) * 1e3)
    return min(per_step), min(per_plan)


def sim_speed(env: gym.Env[np.ndarray, np.ndarray], steps: int = 100_000) -> float:
    """Steps per second with random actions (resets included)."""
    actions = np.random.default_rng(0).uniform(-1, 1, size=(1024, 4)).astype(np.float32)
    env.reset(seed=0)
    start = time.perf_counter()
    for i in range(steps):
        _, _, term, trunc, _ = env.step(actions[i & 1023])
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    console = Console()
    table = Table(title="teachrl core benchmarks")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("target", justify="right")
    for generalize in (False, True):
        us, ms = learner_overhead(generalize)
        label = "with generalization" if generalize else "tabular only"
        table.add_row(f"learner choose+update per step ({label})", f"{us:.1f} us", "<= 20 us")
        table.add_row(f"planning sweeps per episode ({label})", f"{ms:.1f} ms", "")
    raw = sim_speed(KinematicPickPlaceEnv(max_episode_steps=100))
    wrapped = sim_speed(gym.make("teachrl/PickPlaceKinematic-v0"))
    table.add_row("kinematic simulator, raw", f"{raw:,.0f} steps/s", ">= 20,000")
    table.add_row("kinematic simulator, gymnasium.make", f"{wrapped:,.0f} steps/s", "")
    console.print(table)


if __name__ == "__main__":
    # No options: a parser all the same, so that --help says what this prints, as in the others.
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()
    main()
