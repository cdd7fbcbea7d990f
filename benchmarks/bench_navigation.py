"""Room-exit benchmarks: the paper's door detector, the wrapper's cost, and what hd-rl and rl learn
(or any condition, TAMER and COACH included).

Prints three tables:

1. ``doors_detected`` against the generator's ground truth: random poses in random rooms of every
   family, noisy scans (ir-sim's laser model: range noise 0.03 m, beam direction 0.003 rad), doors
   within 5 m. A true door is *visible* when both its jambs are in line of sight and its gap spans
   at least 3 beams; a detection is right when its mean point lies within 0.6 m of a true door's
   centre.
2. The wrapper's overhead: seconds per step of ir-sim's own ``step`` (the three simulator steps of
   one decision, with the scan read) against our whole wrapped environment, same actions; and
   the door detector's milliseconds per scan, on the learner's side.
3. hd-rl from noisy demonstrations and rl from scratch, trained in plain rooms on the ir-sim robot,
   tested greedily on unseen rooms of every family (evaluation seeds, never used in training).

    PYTHONPATH=src .venv/bin/python benchmarks/bench_navigation.py            # all three
    PYTHONPATH=src .venv/bin/python benchmarks/bench_navigation.py --only doors --scans 1000
    PYTHONPATH=src .venv/bin/python benchmarks/bench_navigation.py --only learning --reps 5 \
        --env practice

In the door table, recall(a) is the recall on the doors whose beam through the centre meets
nothing beyond (they open onto open space), walled(b) the doors found / visible among the others
(an L's door in a wall of its cut-away corner opens onto the room's own other wing: no jump in
range to speak of, so no discontinuity pair). ends(c) counts the visible doors whose wall ends
just outside both jambs are in sight too, and gap(d) those with 15 points along the whole gap
in sight, with the recall on them: stricter lines of sight than the ground truth's.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from teachrl.session.evaluation import EvaluateConfig
from teachrl.tasks.navigation.envs import (
    ANGLES,
    RANGE_MAX,
    SUBSTEPS,
    cast_scan,
    make_irsim_env,
)
from teachrl.tasks.navigation.geometry import cast_rays, clearance, inside_polygon
from teachrl.tasks.navigation.laser import detect_doors
from teachrl.tasks.navigation.rooms import FAMILIES, generate_room

MATCH = 0.6
"""Metres between a detection's mean point and a true door's centre for a match."""
WITHIN = 5.0
"""Doors this close (m) are scored."""
DETECTOR_SCANS = 400
"""Scans per family that time the door detector (``--only overhead``)."""


def visible_doors(room, pose: np.ndarray) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    """The centres of the doors within WITHIN whose jambs are both in sight and whose gap spans
    at least three beams."""
    found = []
    p = pose[:2]
    for a, b in room.exits:
        centre = (a + b) / 2
        if np.linalg.norm(centre - p) > WITHIN:
            continue
        ok = True
        for q in (a + 0.1 * (b - a), b - 0.1 * (b - a), centre):
            d = q - p
            dist = float(np.linalg.norm(d))
            hit = cast_rays(p, np.array([np.arctan2(d[1], d[0])]), room.obstacles, dist)[0]
            ok &= hit >= dist - 0.05
        span = abs(np.arctan2(*(b - p)[::-1]) - np.arctan2(*(a - p)[::-1]))
        span = min(span, 2 * np.pi - span)
        if ok and span >= 3 * (ANGLES[1] - ANGLES[0]):
            found.append(centre)
    return found


def in_full_sight(room, pose: np.ndarray, centre: np.ndarray) -> tuple[bool, bool]:  # type: ignore[no-untyped-def]
    """A stricter line of sight to a door: (the wall ends just outside both jambs, on the
    robot's side, are in sight; 15 points along the whole gap are)."""
    p = pose[:2]
    a, b = next(e for e in room.exits if np.allclose((e[0] + e[1]) / 2, centre))
    u = (b - a) / np.linalg.norm(b - a)
    n = np.array([-u[1], u[0]])
    if np.dot(p - centre, n) < 0:
        n = -n

    def sight(q: np.ndarray, tol: float = 0.05) -> bool:
        d = q - p
        dist = float(np.linalg.norm(d))
        angle = np.array([np.arctan2(d[1], d[0])])
        return bool(cast_rays(p, angle, room.obstacles, dist)[0] >= dist - tol)

    ends = sight(a - 0.02 * u + 0.06 * n, 0.03) and sight(b + 0.02 * u + 0.06 * n, 0.03)
    gap = all(sight(a + f * (b - a)) for f in np.linspace(0.02, 0.98, 15))
    return ends, gap


def bench_doors(scans: int, seed: int) -> None:
    """Precision and recall of the door detector on noisy scans, by family: every door-shaped
    gap (:func:`detect_doors`), and the exits among them (gaps onto space the laser does not
    reach), which are what ``doors_detected`` reports."""
    for exits in (False, True):
        _bench_doors(scans, seed, exits)


def random_scan(family: str, rng: np.random.Generator):  # type: ignore[no-untyped-def]
    """A random room of ``family``, a random pose inside it clear of everything, and the noisy
    scan seen from there."""
    room = generate_room(family, rng)
    low, high = room.bounds()
    while True:
        p = rng.uniform(low, high)
        if (
            (room.outline is None or inside_polygon(p, room.outline))
            and clearance(p, room.obstacles) > 0.3
            and not any(inside_polygon(p, f) for f in room.furniture)
        ):
            break
    pose = np.array([p[0], p[1], rng.uniform(-np.pi, np.pi)])
    return room, pose, cast_scan(room, pose, rng)


def bench_detector(scans: int, seed: int) -> None:
    """The door detector's own cost, on the learner's side of every decision: milliseconds per
    scan of :func:`detect_doors` on ``scans`` noisy scans of every family."""
    rng = np.random.default_rng(seed)
    print(f"\ndoor detector (detect_doors), {scans} noisy scans per family:")
    total = 0.0
    for family in FAMILIES:
        ranges = [random_scan(family, rng)[2] for _ in range(scans)]
        t = time.perf_counter()
        for r in ranges:
            detect_doors(r, ANGLES)
        spent = time.perf_counter() - t
        total += spent
        print(f"  {family:<12} {1e3 * spent / scans:.3f} ms per scan")
    print(f"  all          {1e3 * total / (scans * len(FAMILIES)):.3f} ms per scan")


def _bench_doors(scans: int, seed: int, exits: bool) -> None:
    rng = np.random.default_rng(seed)
    what = "exits (doors_detected)" if exits else "all door-shaped gaps (detect_doors)"
    print(f"\n{what} vs ground truth: {scans} noisy scans per family, doors within {WITHIN} m")
    print(
        f"{'family':<12} {'true doors':>10} {'detections':>10} {'precision':>10} {'recall':>8} "
        f"{'recall(a)':>10} {'walled(b)':>9} {'ends(c)':>8} {'gap(d)':>12}"
    )
    for family in FAMILIES:
        tp_d = fp = tp_t = fn = 0
        walled = [0, 0]  # visible doors that open onto the room's own walls, and those found
        ends_seen, gap_seen = [0, 0], [0, 0]
        for _ in range(scans):
            room, pose, ranges = random_scan(family, rng)
            c, s = np.cos(pose[2]), np.sin(pose[2])
            detections = [
                np.array([c * d.point[0] - s * d.point[1], s * d.point[0] + c * d.point[1]])
                + pose[:2]
                for d in detect_doors(ranges, ANGLES)
                if d.distance <= WITHIN and (not exits or d.is_exit(RANGE_MAX))
            ]
            centres = room.door_centres
            for q in detections:
                if np.min(np.linalg.norm(centres - q, axis=1)) <= MATCH:
                    tp_d += 1
                else:
                    fp += 1
            for t in visible_doors(room, pose):
                found = any(np.linalg.norm(q - t) <= MATCH for q in detections)
                tp_t += found
                fn += not found
                if not opens_onto_open_space(room, pose, t):
                    walled[0] += 1
                    walled[1] += found
                ends, gap = in_full_sight(room, pose, t)
                for counter, ok in ((ends_seen, ends), (gap_seen, gap)):
                    counter[0] += ok
                    counter[1] += ok and found
        precision = tp_d / max(tp_d + fp, 1)
        recall = tp_t / max(tp_t + fn, 1)
        open_total, open_found = tp_t + fn - walled[0], tp_t - walled[1]
        print(
            f"{family:<12} {tp_t + fn:>10} {tp_d + fp:>10} {precision:>10.1%} {recall:>8.1%} "
            f"{open_found / max(open_total, 1):>10.1%} {walled[1]:>5}/{walled[0]} "
            f"{ends_seen[0]:>8} {gap_seen[0]:>5} {gap_seen[1] / max(gap_seen[0], 1):>6.1%}"
        )


def opens_onto_open_space(room, pose: np.ndarray, centre: np.ndarray) -> bool:  # type: ignore[no-untyped-def]
    """Whether the beam from ``pose`` through a door's centre meets nothing beyond it (an L's
    door in one of the walls of its cut-away corner opens onto the room's own other wing)."""
    d = centre - pose[:2]
    return bool(
        cast_rays(pose[:2], np.array([np.arctan2(d[1], d[0])]), room.obstacles, RANGE_MAX)[0]
        >= RANGE_MAX - 1e-3
    )


def bench_overhead(steps: int, seed: int) -> None:
    """ir-sim's own step against the whole wrapped environment, on the same commands."""
    env = make_irsim_env("plain")
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, 2)).astype(np.float32)
    actions[:, 0] = np.abs(actions[:, 0]) * 0.5
    sim_time = wrapped_time = 0.0
    env.reset(seed=seed)
    base = env.unwrapped
    for i in range(steps):
        # ir-sim alone: the same three simulator steps and the scan read, straight on its API.
        sim = base._sim  # type: ignore[attr-defined]
        command = np.array([[actions[i, 0] * 0.8], [actions[i, 1] * 1.5]])
        t = time.perf_counter()
        for _ in range(SUBSTEPS):
            sim.step(command)
        sim.get_lidar_scan()
        sim_time += time.perf_counter() - t
        t = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[i])
        wrapped_time += time.perf_counter() - t
        if terminated or truncated:
            env.reset()
    env.close()
    print(f"\nwrapper overhead over {steps} decisions ({SUBSTEPS} ir-sim steps each):")
    print(f"  ir-sim alone   {1e3 * sim_time / steps:.3f} ms per decision")
    print(f"  wrapped env    {1e3 * wrapped_time / steps:.3f} ms per decision")
    print(f"  overhead       {wrapped_time / sim_time - 1:+.1%}")


def bench_learning(
    episodes: int,
    test: int,
    seed: int,
    env: str,
    demos: int,
    conditions: list[str],
    reps: int = 1,
    test_env: str | None = None,
    stream: int = 0,
    rq: dict[str, float] | None = None,
    families: tuple[str, ...] = FAMILIES,
    loop_escape: int = EvaluateConfig.loop_escape,
) -> None:
    """hd-rl and rl trained in plain rooms, tested on every family; with ``reps`` > 1, one run
    per training seed ``seed``, ``seed + 1``, ..., each tested on its own unseen rooms (the
    evaluation stream of its seed), and the mean over runs. ``stream`` 7 tests on the tuning
    rooms (settings are chosen there), 0 on the test rooms; ``rq`` overrides rQ settings."""
    from dataclasses import replace

    from teachrl.core.rq import RQConfig
    from teachrl.session.conditions import get_condition
    from teachrl.session.evaluation import evaluate
    from teachrl.session.training import LearnConfig, learn

    tested_on = test_env or env
    print(
        f"\nlearning in plain rooms on {env}, {episodes} episodes, training seeds {seed}.."
        f"{seed + reps - 1}; tested on {tested_on}, {test} unseen rooms per family and run"
        f" (evaluation stream {stream}, {'tuning' if stream else 'test'} rooms)"
        + (f" {rq}" if rq else "")
    )
    print(
        f"{'condition':<8} {'seed':>4} {'family':<12} {'success':>8} {'collisions':>10} "
        f"{'timeouts':>9}"
    )
    for condition in conditions:
        start = time.perf_counter()
        totals = {f: [0, 0, 0] for f in families}
        for run_seed in range(seed, seed + reps):
            result = learn(
                LearnConfig(
                    task="navigation",
                    env=env,
                    condition=condition,
                    demos=demos,
                    episodes=episodes,
                    seed=run_seed,
                    task_options={"rooms": "plain"},
                    rq=replace(RQConfig(), **(rq or {})),
                )
            )
            for family in families:
                ev = evaluate(
                    result.learner.table,
                    result.task,
                    EvaluateConfig(
                        env=tested_on,
                        episodes=test,
                        seed=run_seed,
                        env_options={"rooms": family},
                        loop_escape=loop_escape,
                        learner=get_condition(condition).learner,  # TAMER's own greedy choice
                    ),
                    stream=stream,
                )
                success = sum(r.success for r in ev.reports)
                collided = sum(
                    r.task_reward <= -100 and not r.success and r.steps < 150 for r in ev.reports
                )
                timeouts = test - success - collided
                for k, v in enumerate((success, collided, timeouts)):
                    totals[family][k] += v
                print(
                    f"{condition:<8} {run_seed:>4} {family:<12} {success / test:>8.0%} "
                    f"{collided / test:>10.0%} {timeouts / test:>9.0%}",
                    flush=True,
                )
        if reps > 1:
            n = reps * test
            for family, (success, collided, timeouts) in totals.items():
                print(
                    f"{condition:<8} {'all':>4} {family:<12} {success / n:>8.1%} "
                    f"{collided / n:>10.1%} {timeouts / n:>9.1%}   ({n} episodes)"
                )
        print(f"  ({condition}: {time.perf_counter() - start:.0f} s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", choices=("doors", "overhead", "learning"))
    parser.add_argument("--scans", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--test", type=int, default=100)
    parser.add_argument("--demos", type=int, default=5)
    parser.add_argument("--env", default="irsim")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--conditions", default="hd-rl,rl")
    parser.add_argument("--reps", type=int, default=1, help="training seeds (one run each)")
    parser.add_argument("--test-env", default=None, help="test on this env (default: --env)")
    parser.add_argument(
        "--stream", type=int, default=0, help="evaluation stream: 0 test rooms, 7 tuning rooms"
    )
    parser.add_argument("--families", default=",".join(FAMILIES), help="families to test on")
    parser.add_argument(
        "--loop-escape",
        type=int,
        default=EvaluateConfig.loop_escape,
        help="tests: entries into one r-state before its next-best r-action (0: off)",
    )
    parser.add_argument(
        "--rq", default="", help="rQ settings, e.g. epsilon=0.2,planning_sweeps=3 (tuning only)"
    )
    args = parser.parse_args()
    if args.only in (None, "doors"):
        bench_doors(args.scans, args.seed)
    if args.only in (None, "overhead"):
        bench_overhead(args.steps, args.seed)
        bench_detector(DETECTOR_SCANS, args.seed)
    if args.only in (None, "learning"):
        bench_learning(
            args.episodes,
            args.test,
            args.seed,
            args.env,
            args.demos,
            args.conditions.split(","),
            args.reps,
            args.test_env,
            args.stream,
            {
                k: float(v) if "." in v else int(v)
                for k, v in (kv.split("=") for kv in args.rq.split(",") if kv)
            },
            tuple(args.families.split(",")),
            args.loop_escape,
        )


if __name__ == "__main__":
    main()
