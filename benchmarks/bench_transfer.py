"""Transfer between the simulators: learn on one, evaluate on the other (and on itself).

For each seed: hd-rl learns on the kinematic simulator and is evaluated on Fetch and on the
kinematic simulator; hd-rl learns on Fetch and is evaluated on the kinematic simulator and on
Fetch. Evaluation tasks come from the evaluation seed stream (``1000 + seed``), never trained on.

With ``--contact`` it instead measures where each simulator's fingers meet the block: the open
hand sweeps sideways past the block at heights above its centre, and the table shows how far the
block moved. Practice in the kinematic simulator transfers only if it pushes where Fetch does.

Run: ``.venv/bin/python benchmarks/bench_transfer.py [--seeds 0 1 2] [--episodes 150]``
or ``.venv/bin/python benchmarks/bench_transfer.py --contact [--seeds 0 1 2]``
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.session.evaluation import EvaluateConfig, evaluate
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks import get_task, make_env
from teachrl.tasks.pickplace.expert import sideways_push

ENVS = ("kinematic", "fetch")
HEIGHTS = tuple(round(0.020 + 0.0025 * i, 4) for i in range(15))
"""Heights (m) of the hand above the block's centre at which ``--contact`` sweeps past it."""


def contact(seeds: list[int]) -> None:
    """Print how far a sideways sweep moves the block at each height, on both simulators."""
    task = get_task("pickplace")
    moved: dict[str, list[float]] = {}
    for name in ENVS:
        env = make_env(task, name, max_episode_steps=1000)
        try:
            moved[name] = [
                float(np.mean([sideways_push(env, h, seed) for seed in seeds])) for h in HEIGHTS
            ]
        finally:
            env.close()
    table = Table(title=f"block moved (m) by a sideways sweep of the open hand; seeds {seeds}")
    table.add_column("hand above the block's centre (m)", justify="right")
    for name in ENVS:
        table.add_column(name, justify="right")
    for i, h in enumerate(HEIGHTS):
        table.add_row(f"{h:.4f}", *(f"{moved[name][i]:.3f}" for name in ENVS))
    Console().print(table)
    for name in ENVS:
        pushed = [h for h, m in zip(HEIGHTS, moved[name], strict=True) if m > 0.005]
        print(f"{name}: highest height that pushes the block {max(pushed, default=0):.4f} m")


def main() -> None:
    """Learn on each simulator, evaluate on both, print the table (and JSON with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--demos", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=150, help="learning episodes")
    parser.add_argument("--tests", type=int, default=100, help="evaluation tasks")
    parser.add_argument("--json", action="store_true", help="also print one JSON line per run")
    parser.add_argument(
        "--contact", action="store_true", help="measure where the fingers meet the block instead"
    )
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    if args.contact:
        contact(args.seeds)
        return
    rows: dict[tuple[str, str], list[dict[str, float]]] = {}
    for seed in args.seeds:
        for source in ENVS:
            start = time.perf_counter()
            result = learn(
                LearnConfig(
                    env=source,
                    condition="hd-rl",
                    demos=args.demos,
                    episodes=args.episodes,
                    seed=seed,
                )
            )
            learn_wall = time.perf_counter() - start
            for target in ENVS:
                start = time.perf_counter()
                scores = evaluate(
                    result.learner.table,
                    result.task,
                    EvaluateConfig(env=target, episodes=args.tests, seed=1000 + seed),
                )
                record = {
                    **scores.to_dict(),
                    "learn_wall": learn_wall,
                    "eval_wall": time.perf_counter() - start,
                }
                rows.setdefault((source, target), []).append(record)
                if args.json:
                    print(json.dumps({"learn": source, "evaluate": target, "seed": seed, **record}))
    table = Table(
        title=f"hd-rl, {args.demos} demos, {args.episodes} episodes; "
        f"{args.tests} evaluation tasks; seeds {args.seeds}"
    )
    for name in ("learned on", "evaluated on", "success", "incomplete", "failed", "learn s"):
        table.add_column(name, justify="left" if "on" in name else "right")
    for (source, target), records in rows.items():

        def mean(key: str, records: list[dict[str, float]] = records) -> float:
            return float(np.mean([r[key] for r in records]))

        per_seed = " ".join(f"{r['success']:.2f}" for r in records)
        table.add_row(
            source,
            target,
            f"{mean('success'):.2f} ({per_seed})",
            f"{mean('incomplete'):.2f}",
            f"{mean('failed'):.2f}",
            f"{mean('learn_wall'):.0f}",
        )
    Console().print(table)


if __name__ == "__main__":
    main()
