"""When a learning run has converged, and what it cost on the robot clock: one definition for
the paper's experiment, the benchmarks and anything else that compares conditions.

**Convergence is the policy's own.** A run keeps a snapshot of its policy before its first real
episode and every few episodes after (:attr:`teachrl.session.training.LearnConfig.snapshot_every`);
after the run every snapshot is scored greedily, with no teacher, on the same held-out tasks
(:func:`teachrl.session.evaluation.score_snapshots`). The run has converged at the first
snapshot from which every later snapshot reaches the threshold (95%), and its *robot time to
convergence* is the robot time before that snapshot, on the one robot clock: its demonstrations
(a person moving the robot, at the teaching speed: :func:`on_robot_clock`) and its real episodes
(motion at the teaching speed plus every second the robot waited for its teacher). Every condition
runs the same number of episodes, so "every later snapshot" means the same for all. A run whose
last snapshot is below the threshold has not converged: it counts with its whole run and makes a
mean over runs a lower bound.

The training episodes' own moving success rate (with the teacher commanding the robot at times)
is kept for the training curves and for comparison with the definition used before, never for
convergence.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from teachrl.core.demonstrations import Trace
from teachrl.teachers.protocol import TEACHING_SPEED

THRESHOLD = 0.95
"""Success on held-out tasks that counts as mastered."""
SNAPSHOT_EVERY = 10
"""Real episodes between policy snapshots."""
SNAPSHOT_TASKS = 30
"""Held-out tasks each snapshot is scored on (the same tasks for every snapshot of a run)."""


def on_robot_clock(motion: float) -> float:
    """Seconds of simulated motion, at the simulator's own speed, on the one robot clock: the
    robot moves at the teaching speed (:attr:`teachrl.session.loop.LoopConfig.speed`) in every
    condition and for every method, and a demonstration is motion too (a person moves the
    robot at that speed). ``demo_time`` (``Trace.duration`` summed) is stamped at the
    simulator's speed and comes here, in the experiment's report, the benchmarks and the peers.

    >>> on_robot_clock(1.0)  # a second of the simulator's motion is four at the teaching speed
    4.0
    """
    return motion / TEACHING_SPEED


def demonstrations_on_robot_clock(traces: Iterable[Trace]) -> float:
    """The robot time of ``traces`` on the one robot clock: each one's motion at the teaching
    speed (:func:`on_robot_clock`), or, for a person's demonstration by keys or in the console,
    the seconds they held the robot (``meta["person_time"]``) where that is longer: the robot
    stands still while they decide on the next key.

    >>> from teachrl.core.demonstrations import Trace
    >>> moved = Trace([{}, {}], [np.zeros(4)], [0.0, 1.0])  # a scripted one: 1 s of motion
    >>> held = Trace([{}, {}], [np.zeros(4)], [0.0, 1.0], meta={"person_time": 9.0})
    >>> demonstrations_on_robot_clock([moved]), demonstrations_on_robot_clock([moved, held])
    (4.0, 13.0)
    """
    return float(
        sum(max(on_robot_clock(t.duration), float(t.meta.get("person_time", 0.0))) for t in traces)
    )


def policy_convergence(scores: Sequence[float], threshold: float = THRESHOLD) -> int | None:
    """The index of the first snapshot from which every later one scores >= ``threshold``;
    None when the last one is below it (never converged) or there is none.

    >>> policy_convergence([0.2, 0.97, 0.9, 0.96, 1.0])
    3
    >>> policy_convergence([1.0, 1.0]), policy_convergence([1.0, 0.5]) is None
    (0, True)
    """
    c = None
    for i in range(len(scores) - 1, -1, -1):
        if scores[i] < threshold - 1e-12:
            break
        c = i
    return c


def snapshot_convergence(
    snapshots: Sequence[Mapping[str, Any]], threshold: float = THRESHOLD, before: float = 0.0
) -> dict[str, Any]:
    """When a run's policy converged (its snapshot rows, :func:`score_snapshots`), and the
    robot time and waiting time it took; an unconverged run counts with its last snapshot.
    ``before`` is the robot time spent before the first real episode (the demonstrations, on
    the robot clock: :func:`on_robot_clock`), which the snapshots' own robot time, the real
    episodes', does not hold.

    >>> rows = [{"episode": e, "robot_time": 2.0 * e, "waiting_time": 0.5 * e, "success": s}
    ...         for e, s in ((0, 0.1), (10, 0.97), (20, 1.0))]
    >>> snapshot_convergence(rows)["robot_time"], snapshot_convergence(rows)["episode"]
    (20.0, 10)
    >>> snapshot_convergence(rows, before=8.0)["robot_time"]
    28.0
    """
    if not snapshots:
        raise ValueError("a run without policy snapshots has no convergence")
    c = policy_convergence([float(s["success"]) for s in snapshots], threshold)
    at = snapshots[c if c is not None else -1]
    return {
        "converged": c is not None,
        "episode": int(at["episode"]),
        "robot_time": before + float(at["robot_time"]),
        "waiting_time": float(at["waiting_time"]),
    }


def ratio_interval(
    numerator: Sequence[float],
    denominator: Sequence[float],
    level: float = 0.9,
    resamples: int = 10_000,
    seed: int = 0,
) -> tuple[float | None, float | None]:
    """A ``level`` confidence interval for ``mean(numerator) / mean(denominator)`` over paired
    runs (the same seed or repetition in both conditions), by the percentile bootstrap: the runs
    are drawn again with replacement, pairs kept together. None for a bound that is infinite
    (resamples whose denominator is 0).

    Convergence episodes spread from 0 to the whole budget across seeds, so a ratio of two means
    over 12 runs moves by tenths from the seeds alone; the interval says by how much.

    >>> lo, hi = ratio_interval([10, 20, 30, 40], [20, 40, 60, 80])
    >>> lo, hi
    (0.5, 0.5)
    >>> lo, hi = ratio_interval([10, 60, 20, 50], [40, 30, 50, 40])
    >>> 0.3 < lo < 0.875 < hi < 1.6
    True
    """
    if len(numerator) != len(denominator) or not numerator:
        raise ValueError("a ratio interval needs the same number (> 0) of paired runs")
    if not 0 < level < 1:
        raise ValueError("level must be in (0, 1)")
    a = np.asarray(numerator, dtype=float)
    b = np.asarray(denominator, dtype=float)
    picks = np.random.default_rng(seed).integers(len(a), size=(resamples, len(a)))
    top, bottom = a[picks].mean(axis=1), b[picks].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(bottom > 0, top / np.where(bottom > 0, bottom, 1.0), np.inf)
    # No interpolation: between a finite resample and an infinite one it would give NaN.
    lo, hi = np.quantile(ratios, [(1 - level) / 2, (1 + level) / 2], method="inverted_cdf")
    return (
        float(lo) if np.isfinite(lo) else None,
        float(hi) if np.isfinite(hi) else None,
    )


def moving_success(successes: Sequence[bool], window: int) -> list[float]:
    """The success rate of the last ``window`` episodes (fewer at the start) after each one.

    >>> moving_success([False, True, True, True], 2)
    [0.0, 0.5, 1.0, 1.0]
    """
    rates = []
    total = 0
    for i, s in enumerate(successes):
        total += bool(s)
        if i >= window:
            total -= bool(successes[i - window])
        rates.append(total / min(i + 1, window))
    return rates


def moving_convergence(successes: Sequence[bool], window: int, threshold: float) -> int | None:
    """The definition used before: the training episode (counted from 1) from which the
    moving success rate of the training episodes stays >= ``threshold`` to the end of the run.
    It credits the teacher's commanded successes to the policy; kept for comparison only.

    >>> moving_convergence([False, True, True, True], 2, 0.95)
    3
    >>> moving_convergence([True, True, False], 2, 0.95) is None
    True
    """
    rates = moving_success(successes, window)
    if not rates or rates[-1] < threshold - 1e-12:
        return None
    below = [j for j, r in enumerate(rates) if r < threshold - 1e-12]
    return below[-1] + 2 if below else 1
