"""Where the room-exit policies fail: r-states of failed test episodes and what seeded them.

Trains ``--conditions`` (default hd-rl and rl) in plain rooms, one run per training seed, tests
each greedily on the TUNING rooms (evaluation stream 7, never the test stream) and prints, over
the failed episodes, the r-states the robot spent its steps in, the action it took there, and
that state's Q-row in the hd-rl table (value, times shown by a demonstration, own updates) next
to rl's greedy action in the same r-state.

    PYTHONPATH=src .venv/bin/python benchmarks/diagnose_navigation.py --env irsim --seeds 1,2,3
"""

from __future__ import annotations

import argparse
from collections import Counter
from typing import Any

import numpy as np

from teachrl.core.rq import RQConfig, RQLearner
from teachrl.session.evaluation import EVALUATION_TAG, evaluation_seeds
from teachrl.session.loop import LoopConfig, TeachingSession
from teachrl.session.training import LearnConfig, learn
from teachrl.tasks import make_env

TUNING_STREAM = 7


def failures(table: Any, task: Any, env_name: str, family: str, rooms: int, seed: int):  # type: ignore[no-untyped-def]
    """(successes, Counter of (r-state, r-action, how) over the steps of failed episodes)."""
    env = make_env(task, env_name, rooms=family)
    learner = RQLearner(RQConfig(epsilon=0.0, explore_new=0.0), table)
    rng = np.random.default_rng(np.random.SeedSequence([EVALUATION_TAG, seed, 1]))
    session = TeachingSession(task, env, learner, rng, None, LoopConfig(ask_when_unknown=False))
    steps: Counter[tuple[Any, Any, str]] = Counter()
    wins = 0
    try:
        for s in evaluation_seeds(seed, rooms, TUNING_STREAM):
            session.begin(s, learn=False, greedy=True)
            trace = []
            while not session.done:
                r = session.step()
                trace.append((r.rstate, r.raction, r.how))
            report = session.report()
            wins += report.success
            if not report.success:
                steps.update(trace)
    finally:
        env.close()
    return wins, steps


def demo_agreement(seeds: list[int], count: int) -> None:
    """How often the scripted demonstrator's r-steps do what ``way`` says (turn towards a side,
    forward when ``front``): the demonstrations of ``learn`` for each training seed."""
    from teachrl.core.demonstrations import tried_episodes
    from teachrl.session.training import load_or_make_demonstrations
    from teachrl.tasks import get_task

    task = get_task("navigation", rooms="plain")
    pairs: Counter[tuple[str, str]] = Counter()
    steps = 0
    for seed in seeds:
        demo_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(4)[0])
        traces = load_or_make_demonstrations(task, count, demo_rng)
        for episode in tried_episodes(traces, task, 0.98):
            for t in episode:
                way = next(a.args[0] for a in t.rstate if a.name == "way")
                pairs[(way, str(t.raction.atom))] += t.steps
                steps += t.steps
    print(f"\ndemonstrations of seeds {seeds} ({count} each): {steps} steps, by way and action")
    for (way, action), n in pairs.most_common():
        agrees = action == f"turn({way})" or (action == "forward" and way == "front")
        mark = "" if agrees else "against"
        print(f"  way({way}) {action:<12} {n:>4} steps {n / steps:>6.1%} {mark}")
    against = sum(
        n
        for (w, a), n in pairs.items()
        if not (a == f"turn({w})" or (a == "forward" and w == "front"))
    )
    print(f"  against way: {against} steps ({against / steps:.1%})")


def short(state: Any) -> str:
    return " ".join(str(a) for a in state if not str(a).startswith("place(in-room"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="irsim")
    parser.add_argument("--seeds", default="1,2,3")
    parser.add_argument("--rooms", type=int, default=50)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--families", default="plain,furnished,l-shaped")
    parser.add_argument("--conditions", default="hd-rl,rl")
    parser.add_argument("--top", type=int, default=8)
    parser.add_argument(
        "--blind-rows", action="store_true", help="print every r-state with no door in sight"
    )
    parser.add_argument(
        "--demos", type=int, default=0, help="only tabulate this many demonstrations per seed"
    )
    args = parser.parse_args()
    if args.demos:
        demo_agreement([int(s) for s in args.seeds.split(",")], args.demos)
        return
    conditions = args.conditions.split(",")
    for seed in (int(s) for s in args.seeds.split(",")):
        tables = {}
        models: dict[str, Any] = {}
        for condition in conditions:
            result = learn(
                LearnConfig(
                    task="navigation",
                    env=args.env,
                    condition=condition,
                    episodes=args.episodes,
                    seed=seed,
                    task_options={"rooms": "plain"},
                )
            )
            tables[condition] = (result.learner.table, result.task)
            models[condition] = result.learner.model
        for condition in conditions:
            table, task = tables[condition]
            shown_states = sum(
                any(table.entry(s, a).shown for a in table.actions(s)) for s in table.states()
            )
            model = models[condition]
            own = {
                (st, a): c.own.visits for st, row in model._cells.items() for a, c in row.items()
            }
            blind = sum(
                n for (st, _), n in own.items() if not any(x.name == "doors_detected" for x in st)
            )
            print(
                f"\n== seed {seed} {condition}: {len(table)} r-states, {shown_states} shown; "
                f"own r-steps {sum(own.values())}, {blind} of them with no door in sight"
            )
            if args.blind_rows:
                for st in table.states():
                    if any(x.name == "doors_detected" for x in st):
                        continue
                    row = " ".join(
                        f"{a.atom}={table.entry(st, a).q:.1f}/sh{table.entry(st, a).shown}"
                        f"/own{own.get((st, a), 0)}"
                        for a in table.actions(st)
                    )
                    print(f"    blind: {short(st)} | {row}")
            for family in [f for f in args.families.split(",") if f]:
                wins, steps = failures(table, task, args.env, family, args.rooms, seed)
                total = sum(steps.values())
                print(f"  {family}: {wins}/{args.rooms} exits; {total} steps in failed episodes")
                by_state: Counter[Any] = Counter()
                for (s, _a, _how), n in steps.items():
                    by_state[s] += n
                for s, n in by_state.most_common(args.top):
                    acts = Counter({(a, h): k for (s2, a, h), k in steps.items() if s2 == s})
                    took = ", ".join(f"{a}[{h}] x{k}" for (a, h), k in acts.most_common(2))
                    row = " ".join(
                        f"{a.atom}={table.entry(s, a).q:.1f}/sh{table.entry(s, a).shown}"
                        f"/own{own.get((s, a), 0)}{'/sug' if table.entry(s, a).suggested else ''}"
                        for a in table.actions(s)
                    )
                    others = []
                    for other in conditions:
                        if other == condition:
                            continue
                        ot = tables[other][0]
                        tried = [a for a in ot.actions(s) if not ot.entry(s, a).suggested]
                        best = max(tried, key=lambda a: ot.q(s, a)).atom if tried else "-"
                        others.append(f"{other}:{best}")
                    print(f"    {n:>4} {short(s)} | took {took} | {row} | {' '.join(others)}")


if __name__ == "__main__":
    main()
