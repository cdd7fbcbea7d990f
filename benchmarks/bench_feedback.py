"""What the user's live feedback buys: episodes until the robot masters pick-and-place, with and
without the simulated teacher, measured in the same run on the kinematic simulator.

For each of 12 seeds, ``hd-rl`` (demonstrations, then RL) and ``hd-rl-fb`` (the same with the
simulated teacher's commands and qualifiers: 20% misrecognized, late, fading, and its answers
when asked, which the robot waits for) learn for ``--episodes`` episodes. The figure is the
experiment's convergence (:mod:`teachrl.experiments.metrics`): the policy is snapshotted every
``--snapshot-every`` episodes, every snapshot is scored greedily with no teacher on the same
``--snapshot-tasks`` held-out tasks, and the run converged at the first snapshot from which every
later one reaches 95%; a run that never gets there counts as the budget, and is flagged. The
ratio compares the two conditions' mean convergence episodes (target: at most 0.5), and beside
it their robot time to convergence on the one robot clock (demonstrations and waits included),
each with its 90% interval over the seeds (a paired bootstrap: the seeds alone move a 12-seed
ratio by tenths).
The final policy is then scored greedily on 100 random tasks from seeds it never saw
(``EvaluateConfig(seed=10_000 + seed)``; target: at least 95%). The same is repeated with the
misrecognition raised to 40%, to see whether learning still converges.

With ``--without-demonstrations`` it compares ``rl`` with ``rl-fb`` instead: what the teacher
buys where nobody showed the task first. ``--peers`` adds ``tamer`` and ``coach``
(:mod:`teachrl.core.human_reward`): the same teacher, clock and r-states, learned from the
teacher's words alone (judgements, and commands as advice), judged by the same convergence.

Run: ``.venv/bin/python benchmarks/bench_feedback.py [--seeds 12] [--episodes 300]``
(``--teacher-option misrecognition=0`` and the like change the simulated teacher of the
feedback runs, to see what part of it helps or hurts; ``--loop-option persistent_feedback=true``
and the like change how every condition learns).
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, fields
from functools import partial
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from teachrl.cli.validate import parse_options
from teachrl.experiments.metrics import (
    SNAPSHOT_TASKS,
    THRESHOLD,
    on_robot_clock,
    ratio_interval,
    snapshot_convergence,
)
from teachrl.session.conditions import get_condition
from teachrl.session.evaluation import EvaluateConfig, evaluate, score_snapshots
from teachrl.session.loop import ASK_POLICIES, LEARNING_LOOP, LoopConfig
from teachrl.session.training import LearnConfig, learn

EARLY = 50
"""Episodes in which failures are counted."""


PEERS = ("tamer", "coach")
"""The human-reward learners ``--peers`` adds."""


def variants(base: str, peers: bool = False) -> dict[str, tuple[str, dict[str, Any]]]:
    """The conditions compared, by name: ``base`` (``hd-rl``, or ``rl`` without demonstrations),
    the same with the simulated teacher, and with the teacher misheard 40% of the time; with
    ``peers``, TAMER and COACH with the same teacher."""
    return {
        base: (base, {}),
        f"{base}-fb": (f"{base}-fb", {}),
        f"{base}-fb (40% misheard)": (f"{base}-fb", {"misrecognition": 0.4}),
        **({name: (name, {}) for name in PEERS} if peers else {}),
    }


@dataclass
class Run:
    """One learning run's figures."""

    variant: str
    seed: int
    to_target: int | None
    """Convergence episode of the policy (None: never converged)."""
    robot_time: float
    """Robot time to convergence (the whole run's when it never converged): the demonstrations, on
    the robot clock, and the real episodes, waits included."""
    waiting: float
    """The part of ``robot_time`` the robot waited for its teacher."""
    final_success: float | None
    interventions: int
    asked: int
    early_failures: int
    """Failed episodes among the first ``EARLY`` (the jump start feedback gives)."""
    wall: float


@dataclass(frozen=True)
class Settings:
    """What every run of one benchmark invocation shares (from the command line)."""

    episodes: int
    snapshot_every: int
    snapshot_tasks: int
    ask: str
    command_margin: float
    rule_escape: bool
    stand_escape: bool
    teacher: dict[str, Any]
    """Simulated-teacher options for every condition (a variant's own ones win)."""
    loop: dict[str, Any]
    """``LoopConfig`` settings for every condition."""
    demos: int


def run_one(settings: Settings, job: tuple[str, tuple[str, dict[str, Any]], int]) -> Run:
    """Learn one variant (its name, and its condition and teacher options) on one seed; judge
    its convergence on its snapshots; test it."""
    variant, spec, seed = job
    episodes, every, tasks = settings.episodes, settings.snapshot_every, settings.snapshot_tasks
    escape, stand, teacher = settings.rule_escape, settings.stand_escape, settings.teacher
    condition, options = spec
    options = {**teacher, **options}  # a variant's own option (40% misheard) stays its own
    kind = get_condition(condition).learner  # whose greedy choice the tests use
    start = time.perf_counter()
    result = learn(
        LearnConfig(
            condition=condition,
            episodes=episodes,
            seed=seed,
            demos=settings.demos,
            teacher_options=options,
            snapshot_every=every,
            loop=LoopConfig(
                ask=settings.ask, command_margin=settings.command_margin, **settings.loop
            ),
        )
    )
    successes = [r.success for r in result.episodes]
    judged = snapshot_convergence(
        score_snapshots(
            result.snapshots,
            result.task,
            EvaluateConfig(
                episodes=tasks, seed=seed, rule_escape=escape, stand_escape=stand, learner=kind
            ),
        ),
        THRESHOLD,
        before=on_robot_clock(result.demo_time),  # the demonstrations cost robot time too
    )
    final = evaluate(
        result.learner.table,
        result.task,
        EvaluateConfig(seed=10_000 + seed, rule_escape=escape, stand_escape=stand, learner=kind),
    )
    interventions = sum(
        v for r in result.episodes for k, v in r.interventions.items() if k != "asked"
    )
    asked = sum(r.interventions.get("asked", 0) for r in result.episodes)
    early = sum(not s for s in successes[:EARLY])
    return Run(
        variant,
        seed,
        judged["episode"] if judged["converged"] else None,
        judged["robot_time"],
        judged["waiting_time"],
        final.success,
        interventions,
        asked,
        early,
        time.perf_counter() - start,
    )


def main() -> None:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="seeds are first-seed .. first-seed + seeds - 1 (settings are tuned from 100 on)",
    )
    parser.add_argument("--episodes", type=int, default=250)
    parser.add_argument(
        "--demos",
        type=int,
        default=LearnConfig.demos,
        help="scripted, noisy demonstrations hd-rl and hd-rl-fb start from",
    )
    parser.add_argument(
        "--without-demonstrations",
        action="store_true",
        help="compare rl with rl-fb instead: feedback where nobody showed the task",
    )
    parser.add_argument(
        "--peers",
        action="store_true",
        help="also run TAMER and COACH with the same teacher (learning from its words alone)",
    )
    parser.add_argument("--snapshot-every", type=int, default=5)
    parser.add_argument("--snapshot-tasks", type=int, default=SNAPSHOT_TASKS)
    # The experiment's settings (PaperConfig); --ask unseen --command-margin 0 is the paper's.
    parser.add_argument("--ask", default=LEARNING_LOOP.ask, choices=ASK_POLICIES)
    parser.add_argument("--command-margin", type=float, default=LEARNING_LOOP.command_margin)
    parser.add_argument(
        "--stand-escape",
        action="store_true",
        help="tests give up a learned r-action that left the robot standing "
        "(LoopConfig.stand_escape)",
    )
    parser.add_argument(
        "--no-rule-escape",
        action="store_true",
        help="tests repeat a generalized rule that gets the robot nowhere (LoopConfig.rule_escape)",
    )
    parser.add_argument(
        "--teacher-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a simulated teacher option for the feedback runs (misrecognition=0: heard right "
        "every time); the 40%%-misheard run keeps its misrecognition",
    )
    parser.add_argument(
        "--loop-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a LoopConfig setting for every condition's learning (persistent_feedback=true)",
    )
    args = parser.parse_args()
    teacher = parse_options(args.teacher_option)
    loop = parse_options(args.loop_option)
    own_flags = {"ask", "command_margin"}
    unknown = (set(loop) - {f.name for f in fields(LoopConfig)}) | (own_flags & set(loop))
    if unknown:
        parser.error(
            f"--loop-option: {', '.join(sorted(unknown))} is not a LoopConfig setting "
            "here (--ask and --command-margin have their own flags)"
        )
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    base = "rl" if args.without_demonstrations else "hd-rl"
    fb, noisy_name = f"{base}-fb", f"{base}-fb (40% misheard)"
    compared = variants(base, args.peers)
    settings = Settings(
        episodes=args.episodes,
        snapshot_every=args.snapshot_every,
        snapshot_tasks=args.snapshot_tasks,
        ask=args.ask,
        command_margin=args.command_margin,
        rule_escape=not args.no_rule_escape,
        stand_escape=args.stand_escape,
        teacher=teacher,
        loop=loop,
        demos=args.demos,
    )
    jobs = [(variant, compared[variant], seed) for seed in seeds for variant in compared]
    start = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(partial(run_one, settings), jobs))
    wall = time.perf_counter() - start
    by: dict[str, list[Run]] = {v: [r for r in runs if r.variant == v] for v in compared}

    console = Console(width=130)
    per_seed = Table(
        title=f"convergence episode of the policy: every later snapshot (every "
        f"{args.snapshot_every} episodes, {args.snapshot_tasks} held-out tasks, no teacher) "
        f">= {THRESHOLD:.0%}; in brackets its robot time (s)"
    )
    per_seed.add_column("seed", justify="right")
    for v in compared:
        per_seed.add_column(v, justify="right")
    per_seed.add_column(f"final ({' / '.join(compared)})", justify="right")
    for i, seed in enumerate(seeds):
        cells = []
        for v in compared:
            r = by[v][i]
            conv = str(r.to_target) if r.to_target is not None else f">{args.episodes}"
            cells.append(f"{conv} ({r.robot_time:.0f})")
        cells.append(" / ".join(f"{by[v][i].final_success:.0%}" for v in compared))
        per_seed.add_row(str(seed), *cells)
    console.print(per_seed)

    def values(v: str, field: str = "to_target") -> list[float]:
        return [args.episodes if x is None else x for x in (getattr(r, field) for r in by[v])]

    def mean_of(v: str, field: str = "to_target") -> float:
        return float(np.mean(values(v, field)))

    def interval(field: str, of: str = fb, to: str = base) -> str:
        lo, hi = ratio_interval(values(of, field), values(to, field))
        low = "-" if lo is None else f"{lo:.2f}"
        return f"[{low}, {'unbounded' if hi is None else f'{hi:.2f}'}]"

    summary = Table(
        title=f"summary over {args.seeds} seeds, "
        f"{0 if args.without_demonstrations else args.demos} demonstrations each "
        f"({wall:.0f} s on 2 processes)"
    )
    for column in (
        "condition",
        "mean convergence episode",
        "median",
        "converged",
        "robot time (s)",
        "of it waiting (s)",
        "final success",
        f"failures in first {min(EARLY, args.episodes)}",
        "feedback / run",
        "asked / run",
    ):
        summary.add_column(column, justify="right")
    for v in compared:
        reached = [r.to_target for r in by[v] if r.to_target is not None]
        finals = [r.final_success for r in by[v] if r.final_success is not None]
        summary.add_row(
            v,
            f"{mean_of(v):.1f}",
            f"{np.median([r.to_target or args.episodes for r in by[v]]):.0f}",
            f"{len(reached)}/{args.seeds}",
            f"{mean_of(v, 'robot_time'):.1f}",
            f"{mean_of(v, 'waiting'):.1f}",
            f"{np.mean(finals):.1%}" if finals else "-",
            f"{np.mean([r.early_failures for r in by[v]]):.1f}",
            f"{np.mean([r.interventions for r in by[v]]):.0f}",
            f"{np.mean([r.asked for r in by[v]]):.0f}",
        )
    console.print(summary)
    ratio = mean_of(fb) / mean_of(base)
    pairs = list(zip(values(fb), values(base), strict=True))
    sooner, later = sum(f < r for f, r in pairs), sum(f > r for f, r in pairs)
    robot = mean_of(fb, "robot_time") / mean_of(base, "robot_time")
    final = np.mean([r.final_success for r in by[fb]])
    noisy = by[noisy_name]
    converged = sum(r.to_target is not None for r in noisy)
    bound = any(r.to_target is None for r in by[base] + by[fb])
    console.print(
        f"ratio {fb} / {base} (mean convergence episode of the policy): [bold]{ratio:.2f}[/] "
        f"(target <= 0.50){' (some runs never converged: counted as the budget)' if bound else ''}"
        f"; robot time to convergence, waits included: {robot:.2f}\n"
        f"90% interval over the seeds (paired bootstrap): episodes {interval('to_target')}, "
        f"robot time {interval('robot_time')}; {fb} converged sooner on {sooner} seeds, "
        f"later on {later}, at the same snapshot on {len(seeds) - sooner - later}\n"
        f"{fb} final success on 100 unseen tasks: [bold]{final:.1%}[/] (target >= 95%)\n"
        f"40% misrecognition: converged in {converged}/{len(noisy)} runs, "
        f"final success {np.mean([r.final_success for r in noisy]):.1%}"
    )
    for peer in (p for p in PEERS if p in compared):
        console.print(
            f"{peer} / {fb}: episodes {mean_of(peer) / mean_of(fb):.2f} "
            f"{interval('to_target', peer, fb)}, robot time "
            f"{mean_of(peer, 'robot_time') / mean_of(fb, 'robot_time'):.2f} "
            f"{interval('robot_time', peer, fb)}; converged in "
            f"{sum(r.to_target is not None for r in by[peer])}/{len(by[peer])} runs "
            "(a run that never converged counts as the budget)"
        )


if __name__ == "__main__":
    main()
