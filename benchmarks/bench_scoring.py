"""Scoring a run's policy snapshots, simulated and replayed, measured in the same run.

Every snapshot of a learning run is scored greedily on the same held-out tasks; where a snapshot
sends the actions an earlier one sent on a task, :class:`teachrl.session.replay.ReplayEnv`
answers from memory (``docs/experiments.md``). For each (task, environment) this learns one run
of the experiment's length and snapshot period (the seeds are tuning seeds, 1 on), then scores
its snapshots both ways, interleaved ``--repeats`` times so that machine noise hits both alike,
and prints: whether the rows are identical (they must be), the share of steps answered from
memory, the seconds of each way (median) and the speed-up. Learning is not timed.

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/bench_scoring.py [--seeds 2] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import statistics
import time

from rich.console import Console
from rich.table import Table

from teachrl.experiments.metrics import SNAPSHOT_TASKS
from teachrl.experiments.paper import DEFAULT_EPISODES
from teachrl.session.evaluation import EvaluateConfig, score_snapshots
from teachrl.session.replay import ReplayEnv
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks import make_env

SETUPS = {
    # (task, env, condition, episodes, snapshot period): the experiment's on Fetch, and
    # navigation's study (docs/navigation.md: 40 episodes, snapshots every 5)
    "fetch": ("pickplace", "fetch", "hd-rl", DEFAULT_EPISODES, 10),
    "irsim": ("navigation", "irsim", "hd-rl", 40, 5),
}


def main() -> None:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=2, help="tuning seeds 1 .. seeds")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", choices=sorted(SETUPS), help="one environment only")
    args = parser.parse_args()
    console = Console()
    table = Table(title="snapshot scoring, simulated against replayed (same run)")
    for name in ("environment", "seed", "snapshots", "rows identical", "steps from memory",
                 "simulated (s)", "replayed (s)", "speed-up"):  # fmt: skip
        table.add_column(name, justify="right")
    for env_name, (task, env, condition, episodes, every) in SETUPS.items():
        if args.only and env_name != args.only:
            continue
        for seed in range(1, args.seeds + 1):
            console.print(f"learning {condition} on {env_name}, seed {seed} ...")
            run = learn(
                LearnConfig(
                    task=task, condition=condition, episodes=episodes, seed=seed, env=env,
                    snapshot_every=every,
                )
            )  # fmt: skip
            config = EvaluateConfig(env=env, episodes=SNAPSHOT_TASKS, seed=seed)
            times: dict[str, list[float]] = {"simulated": [], "replayed": []}
            rows: dict[str, list[dict[str, object]]] = {}
            share = 0.0
            for _ in range(args.repeats):
                for way, made in (
                    ("simulated", make_env(run.task, env)),
                    ("replayed", ReplayEnv(make_env(run.task, env))),
                ):  # both envs made before the clock starts
                    start = time.process_time()
                    rows[way] = score_snapshots(run.snapshots, run.task, config, env=made)
                    times[way].append(time.process_time() - start)
                    made.close()
                    if isinstance(made, ReplayEnv):
                        share = made.hit_rate
            simulated = statistics.median(times["simulated"])
            replayed = statistics.median(times["replayed"])
            row = (
                env_name,
                str(seed),
                str(len(run.snapshots)),
                "yes" if rows["simulated"] == rows["replayed"] else "[red]NO[/]",
                f"{share:.0%}",
                f"{simulated:.1f}",
                f"{replayed:.1f}",
                f"x{simulated / replayed:.2f}",
            )
            table.add_row(*row)
            console.print("  " + " | ".join(row))  # as it comes: a long run killed keeps it
    console.print(table)
    console.print("times are CPU seconds of this process (median of the repeats)")


if __name__ == "__main__":
    main()
