"""What the user's live feedback buys: episodes until the robot masters pick-and-place, with and
without the simulated teacher, measured in the same run on the kinematic simulator.

For each of 12 seeds, ``hd-rl`` (demonstrations, then RL) and ``hd-rl-fb`` (the same with the
simulated teacher's commands and qualifiers: 20% misrecognized, late, fading) learn for up to
``--episodes`` episodes; the figure is the first episode at which the moving success rate over
the last 20 episodes reaches 95% (a run that never gets there counts as the budget, and is
flagged). The ratio compares the two conditions' means (target: at most 0.5). The final policy
of ``hd-rl-fb`` is then scored greedily on 100 random tasks from seeds it never saw
(``EvaluateConfig(seed=10_000 + seed)``; target: at least 95%). The same is repeated with the
misrecognition raised to 40%, to see whether learning still converges.

Run: ``.venv/bin/python benchmarks/bench_feedback.py [--seeds 12] [--episodes 300]``
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.session.evaluation import EvaluateConfig, evaluate
from teachrl.session.training import LearnConfig, learn

WINDOW = 20
"""Episodes in the moving success rate."""
TARGET = 0.95
"""Moving success rate that counts as mastered."""
EARLY = 50
"""Episodes in which failures are counted."""

VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "hd-rl": ("hd-rl", {}),
    "hd-rl-fb": ("hd-rl-fb", {}),
    "hd-rl-fb (40% misheard)": ("hd-rl-fb", {"misrecognition": 0.4}),
}


def episodes_to_target(
    successes: list[bool], window: int = WINDOW, target: float = TARGET
) -> int | None:
    """The first episode (counted from 1) at which the last ``window`` episodes' success rate
    reaches ``target``, or None.

    >>> episodes_to_target([False] * 5 + [True] * 20)
    25
    """
    for end in range(window, len(successes) + 1):
        if np.mean(successes[end - window : end]) >= target:
            return end
    return None


@dataclass
class Run:
    """One learning run's figures."""

    variant: str
    seed: int
    to_target: int | None
    final_success: float | None
    interventions: int
    asked: int
    early_failures: int
    """Failed episodes among the first ``EARLY`` (the jump start feedback gives)."""
    wall: float


def run_one(args: tuple[str, int, int, bool]) -> Run:
    """Learn one variant on one seed; evaluate its final policy when asked."""
    variant, seed, episodes, score = args
    condition, options = VARIANTS[variant]
    start = time.perf_counter()
    result = learn(
        LearnConfig(condition=condition, episodes=episodes, seed=seed, teacher_options=options)
    )
    successes = [r.success for r in result.episodes]
    final = None
    if score:
        final = evaluate(result.learner.table, result.task, EvaluateConfig(seed=10_000 + seed))
    interventions = sum(
        v for r in result.episodes for k, v in r.interventions.items() if k != "asked"
    )
    asked = sum(r.interventions.get("asked", 0) for r in result.episodes)
    early = sum(not s for s in successes[:EARLY])
    return Run(
        variant,
        seed,
        episodes_to_target(successes),
        final.success if final is not None else None,
        interventions,
        asked,
        early,
        time.perf_counter() - start,
    )


def main() -> None:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args()
    jobs = [
        (variant, seed, args.episodes, variant != "hd-rl")
        for seed in range(args.seeds)
        for variant in VARIANTS
    ]
    start = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(run_one, jobs))
    wall = time.perf_counter() - start
    by: dict[str, list[Run]] = {v: [r for r in runs if r.variant == v] for v in VARIANTS}

    console = Console(width=130)
    per_seed = Table(title=f"episodes until {TARGET:.0%} moving success (window {WINDOW})")
    per_seed.add_column("seed", justify="right")
    for v in VARIANTS:
        per_seed.add_column(v, justify="right")
    per_seed.add_column("final (fb / fb 40%)", justify="right")
    for seed in range(args.seeds):
        cells = []
        for v in VARIANTS:
            r = by[v][seed]
            cells.append(str(r.to_target) if r.to_target is not None else f">{args.episodes}")
        fb, fb40 = by["hd-rl-fb"][seed], by["hd-rl-fb (40% misheard)"][seed]
        cells.append(f"{fb.final_success:.0%} / {fb40.final_success:.0%}")
        per_seed.add_row(str(seed), *cells)
    console.print(per_seed)

    def mean_to_target(v: str) -> float:
        return float(np.mean([r.to_target or args.episodes for r in by[v]]))

    summary = Table(title=f"summary over {args.seeds} seeds ({wall:.0f} s on 2 processes)")
    for column in (
        "condition",
        "mean episodes to 95%",
        "median",
        "reached",
        "final success",
        f"failures in first {EARLY}",
        "feedback / run",
        "asked / run",
    ):
        summary.add_column(column, justify="right")
    for v in VARIANTS:
        reached = [r.to_target for r in by[v] if r.to_target is not None]
        finals = [r.final_success for r in by[v] if r.final_success is not None]
        summary.add_row(
            v,
            f"{mean_to_target(v):.1f}",
            f"{np.median([r.to_target or args.episodes for r in by[v]]):.0f}",
            f"{len(reached)}/{args.seeds}",
            f"{np.mean(finals):.1%}" if finals else "-",
            f"{np.mean([r.early_failures for r in by[v]]):.1f}",
            f"{np.mean([r.interventions for r in by[v]]):.0f}",
            f"{np.mean([r.asked for r in by[v]]):.0f}",
        )
    console.print(summary)
    ratio = mean_to_target("hd-rl-fb") / mean_to_target("hd-rl")
    final = np.mean([r.final_success for r in by["hd-rl-fb"]])
    noisy = by["hd-rl-fb (40% misheard)"]
    converged = sum(r.to_target is not None for r in noisy)
    console.print(
        f"ratio hd-rl-fb / hd-rl (mean episodes to 95%): [bold]{ratio:.2f}[/] (target <= 0.50; "
        f"a window of {WINDOW} makes {WINDOW / mean_to_target('hd-rl'):.2f} the lowest possible)\n"
        f"hd-rl-fb final success on 100 unseen tasks: [bold]{final:.1%}[/] (target >= 95%)\n"
        f"40% misrecognition: converged in {converged}/{len(noisy)} runs, "
        f"final success {np.mean([r.final_success for r in noisy]):.1%}"
    )


if __name__ == "__main__":
    main()
