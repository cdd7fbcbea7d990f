"""Benchmark: how well each condition learns pick-and-place, on tasks training never saw.

For every seed, ``learn(condition, demos, episodes, seed)`` then ``evaluate`` of its final policy
on 100 random tasks from the evaluation seed stream (seed 1000 + s, never used in training),
exactly what ``teachrl learn`` + ``teachrl evaluate --json`` do. Repetitions run on both cores.
Prints per-condition success / incomplete / failed (mean and worst seed), the convergence episode
of the policy (the experiment's definition, :mod:`teachrl.experiments.metrics`: every later
snapshot, scored greedily with no teacher on held-out tasks, reaches 95%) and its robot time on
the one robot clock, and wall time.

Run: ``.venv/bin/python benchmarks/bench_learning.py [--env kinematic] [--seeds 12]
[--first-seed 0] [--conditions hd-rl,rl] [--episodes 100] [--demos 5] [--snapshot-every 5]``
(any condition: ``--conditions rl-fb,tamer,coach`` compares TAMER and COACH with teachrl's
feedback learner, each tested with its own greedy choice).
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.errors import UserError
from teachrl.experiments.metrics import (
    SNAPSHOT_TASKS,
    THRESHOLD,
    on_robot_clock,
    snapshot_convergence,
)
from teachrl.session.conditions import get_condition
from teachrl.session.evaluation import EvaluateConfig, evaluate, score_snapshots
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks.pickplace import PickPlaceTask


def one(args: tuple[str, str, int, int, int, int, bool]) -> dict[str, Any]:
    env, condition, demos, episodes, seed, every, escape = args
    start = time.perf_counter()
    result = learn(
        LearnConfig(
            env=env,
            condition=condition,
            demos=demos,
            episodes=episodes,
            seed=seed,
            snapshot_every=every,
        )
    )
    kind = get_condition(condition).learner  # whose greedy choice the tests use
    score = evaluate(
        result.learner.table,
        result.task,
        EvaluateConfig(env=env, episodes=100, seed=1000 + seed, rule_escape=escape, learner=kind),
    )
    judged = snapshot_convergence(
        score_snapshots(
            result.snapshots,
            result.task,
            EvaluateConfig(
                env=env, episodes=SNAPSHOT_TASKS, seed=seed, rule_escape=escape, learner=kind
            ),
        ),
        THRESHOLD,
        before=on_robot_clock(result.demo_time),  # the demonstrations cost robot time too
    )
    return {
        "condition": condition,
        "seed": seed,
        **score.to_dict(),
        "reached": judged["episode"] if judged["converged"] else None,
        "robot_time": judged["robot_time"],
        "feedback": sum(
            v for e in result.episodes for k, v in e.interventions.items() if k != "asked"
        ),
        "wall": time.perf_counter() - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="kinematic", choices=tuple(PickPlaceTask.envs))
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first-seed, ...")
    parser.add_argument("--conditions", default="hd-rl,rl")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--demos", type=int, default=5)
    parser.add_argument("--snapshot-every", type=int, default=5)
    parser.add_argument(
        "--no-rule-escape",
        action="store_true",
        help="tests repeat a generalized rule that gets the robot nowhere (LoopConfig.rule_escape)",
    )
    args = parser.parse_args()
    try:  # a misspelt condition, in one line before any work (not from a worker, at the end)
        for name in args.conditions.split(","):
            get_condition(name)
    except UserError as error:
        parser.error(f"--conditions: {error}")
    jobs = [
        (args.env, c, args.demos, args.episodes, s, args.snapshot_every, not args.no_rule_escape)
        for c in args.conditions.split(",")
        for s in range(args.first_seed, args.first_seed + args.seeds)
    ]
    with ProcessPoolExecutor(2) as pool:
        rows = list(pool.map(one, jobs))
    shown = [c for c in args.conditions.split(",") if get_condition(c).demonstrations]
    demos = f"{args.demos} demonstrations for {', '.join(shown)}" if shown else "no demonstrations"
    table = Table(
        title=f"{args.env}: {demos}, {args.episodes} episodes, "
        f"{args.seeds} seeds from {args.first_seed}, 100 unseen tasks each"
    )
    for col in (
        "condition",
        "success",
        "worst seed",
        "incomplete",
        "failed",
        "converged at (policy)",
        "robot s to it",
        "feedback/run",
        "wall s/run",
    ):
        table.add_column(col, justify="right")
    for condition in args.conditions.split(","):
        mine = [r for r in rows if r["condition"] == condition]
        reached = [r["reached"] for r in mine if r["reached"] is not None]
        table.add_row(
            condition,
            f"{np.mean([r['success'] for r in mine]):.1%}",
            f"{min(r['success'] for r in mine):.0%}",
            f"{np.mean([r['incomplete'] for r in mine]):.1%}",
            f"{np.mean([r['failed'] for r in mine]):.1%}",
            f"median {np.median(reached):.0f} ({len(reached)}/{len(mine)})" if reached else "never",
            f"{np.mean([r['robot_time'] for r in mine]):.0f}"
            + ("" if len(reached) == len(mine) else " (≥)"),
            f"{np.mean([r['feedback'] for r in mine]):.0f}",
            f"{np.mean([r['wall'] for r in mine]):.1f}",
        )
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
