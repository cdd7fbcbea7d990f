"""What the user's live feedback buys: episodes until the robot masters pick-and-place, with and
without the simulated teacher, measured in the same run on the kinematic simulator.

For each of 12 seeds, ``hd-rl`` (demonstrations, then RL) and ``hd-rl-fb`` (the same with the
simulated teacher's commands and qualifiers: 20% misrecognized, late, fading) learn for
``--episodes`` episodes. The figure is the experiment report's convergence episode
(:func:`teachrl.experiments.report.convergence_episode`): the first episode from which the
moving success rate over the last 20 episodes (fewer at the start of the run) stays at or above
95% to the end of the run; a run that never gets there counts as the budget, and is flagged. The
ratio compares the two conditions' means (target: at most 0.5). The looser "first full window of
20 at 95%" (:func:`~teachrl.experiments.report.first_reaching`, at least 20 by construction) is
printed beside it. The final policy of ``hd-rl-fb`` is then scored greedily on 100 random tasks
from seeds it never saw (``EvaluateConfig(seed=10_000 + seed)``; target: at least 95%). The same
is repeated with the misrecognition raised to 40%, to see whether learning still converges.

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

from teachrl.experiments.report import convergence_episode, first_reaching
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


@dataclass
class Run:
    """One learning run's figures."""

    variant: str
    seed: int
    to_target: int | None
    """Convergence episode (None: never converged)."""
    first_window: int | None
    """First full window at the target (None: never)."""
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
        convergence_episode(successes, WINDOW, TARGET),
        first_reaching(successes, WINDOW, TARGET),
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
    per_seed = Table(
        title=f"convergence episode: moving success (window {WINDOW}) stays >= {TARGET:.0%}; "
        "in brackets the first full window at it"
    )
    per_seed.add_column("seed", justify="right")
    for v in VARIANTS:
        per_seed.add_column(v, justify="right")
    per_seed.add_column("final (fb / fb 40%)", justify="right")
    for seed in range(args.seeds):
        cells = []
        for v in VARIANTS:
            r = by[v][seed]
            conv = str(r.to_target) if r.to_target is not None else f">{args.episodes}"
            full = str(r.first_window) if r.first_window is not None else "-"
            cells.append(f"{conv} ({full})")
        fb, fb40 = by["hd-rl-fb"][seed], by["hd-rl-fb (40% misheard)"][seed]
        cells.append(f"{fb.final_success:.0%} / {fb40.final_success:.0%}")
        per_seed.add_row(str(seed), *cells)
    console.print(per_seed)

    def mean_of(v: str, field: str = "to_target") -> float:
        return float(np.mean([getattr(r, field) or args.episodes for r in by[v]]))

    summary = Table(title=f"summary over {args.seeds} seeds ({wall:.0f} s on 2 processes)")
    for column in (
        "condition",
        "mean convergence episode",
        "median",
        "converged",
        "first full window",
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
            f"{mean_of(v):.1f}",
            f"{np.median([r.to_target or args.episodes for r in by[v]]):.0f}",
            f"{len(reached)}/{args.seeds}",
            f"{mean_of(v, 'first_window'):.1f}",
            f"{np.mean(finals):.1%}" if finals else "-",
            f"{np.mean([r.early_failures for r in by[v]]):.1f}",
            f"{np.mean([r.interventions for r in by[v]]):.0f}",
            f"{np.mean([r.asked for r in by[v]]):.0f}",
        )
    console.print(summary)
    ratio = mean_of("hd-rl-fb") / mean_of("hd-rl")
    loose = mean_of("hd-rl-fb", "first_window") / mean_of("hd-rl", "first_window")
    final = np.mean([r.final_success for r in by["hd-rl-fb"]])
    noisy = by["hd-rl-fb (40% misheard)"]
    converged = sum(r.to_target is not None for r in noisy)
    console.print(
        f"ratio hd-rl-fb / hd-rl (mean convergence episode): [bold]{ratio:.2f}[/] "
        f"(target <= 0.50); on the first full window: {loose:.2f} "
        f"(at least {WINDOW / mean_of('hd-rl', 'first_window'):.2f} by construction)\n"
        f"hd-rl-fb final success on 100 unseen tasks: [bold]{final:.1%}[/] (target >= 95%)\n"
        f"40% misrecognition: converged in {converged}/{len(noisy)} runs, "
        f"final success {np.mean([r.final_success for r in noisy]):.1%}"
    )


if __name__ == "__main__":
    main()
