"""The summary of the paper's experiment (``results.json``): convergence of every repetition,
each condition's figures pooled over its repetitions, the speed-up, the interventions and
Figure 5's curves. Everything is computed from the repetitions' records
(:func:`teachrl.experiments.paper.run_repetition`), so the definitions can change without
running anything again; convergence itself is defined in :mod:`teachrl.experiments.metrics`.
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from teachrl.experiments.metrics import moving_convergence, on_robot_clock, snapshot_convergence
from teachrl.experiments.paper import EXPERIMENT_CONDITIONS, PaperConfig
from teachrl.experiments.records import RepetitionRecord

PAPER = {
    "table2": {
        "rl": {"demos": 0.0, "simulation": 0.0, "rl": 16168.896, "total": 16168.896},
        "hd-rl": {"demos": 300.0, "simulation": 0.0, "rl": 11056.56, "total": 11356.56},
        "hd-s-rl": {"demos": 300.0, "simulation": 25.628, "rl": 6729.399, "total": 7055.027},
        "hd-s-rl-fb": {"demos": 300.0, "simulation": 19.348, "rl": 3242.273, "total": 3561.621},
    },
    "ratio_total": 16168.896 / 3561.621,
    "ratio_rl": 16168.896 / 3242.273,
    "test": {"success": 0.88, "incomplete": 0.07, "failed": 0.05},
    "interventions": {"command_share": 0.6, "qualifier_share": 0.4, "with_demos_ratio": 0.5},
}
"""The paper's numbers (Table 2, section 4), for the side-by-side comparison."""

SMOOTHING = 5
"""Episodes in the moving average Figure 5 draws (of every repetition, before averaging)."""
KINDS = ("command", "qualifier", "control", "unknown", "asked")
"""Intervention kinds the loop counts (``asked``: the robot asked in an unseen r-state)."""


def convergence(record: RepetitionRecord, window: int, threshold: float) -> dict[str, Any]:
    """The convergence of one repetition (:mod:`teachrl.experiments.metrics`): when its policy
    converged, and the time it took on every clock.

    The robot time counts the demonstrations, on the robot clock (:func:`on_robot_clock`: a
    person moves the robot at the teaching speed; ``record.demo_time`` is the traces' own time,
    at the simulator's speed), and the real episodes before the converged snapshot, waits
    included. The simulated practice up to that snapshot is the practice before the first real
    episode and the run's practice after episodes times ``c / n`` (on both clocks): the
    practice after every real episode has the same robot-time budget.
    Table 2's total adds the practice's wall time, as the paper's does: it is time the robot
    waits. ``moving`` is the definition used before (training episodes' moving success), on
    the same clock, kept to show what the change of definition moved.
    """
    episodes = record.episodes
    n = len(episodes)
    demonstrations = on_robot_clock(record.demo_time)
    policy = snapshot_convergence(
        [s.to_dict() for s in record.snapshots], threshold, before=demonstrations
    )
    upto = policy["episode"]
    share = upto / n if n else 0.0
    first, first_wall = record.first_practice_time, record.first_practice_wall
    simulation = first + (record.simulation_time - first) * share
    simulation_wall = first_wall + (record.simulation_wall - first_wall) * share
    robot = policy["robot_time"]
    interventions = {k: sum(e.interventions.get(k, 0) for e in episodes[:upto]) for k in KINDS}
    m = moving_convergence([e.success for e in episodes], window, threshold)
    m_upto = m if m is not None else n
    return {
        "converged": policy["converged"],
        "episode": upto,
        "episodes_run": n,
        "robot_time": robot,
        "episodes_robot_time": robot - demonstrations,
        "waiting_time": policy["waiting_time"],
        "simulation_time": simulation,
        "simulation_wall": simulation_wall,
        "demo_time": demonstrations,
        "total_time": robot + simulation_wall,
        "interventions": interventions,
        "moving": {
            "converged": m is not None,
            "episode": m_upto,
            "robot_time": demonstrations + float(sum(e.robot_time for e in episodes[:m_upto])),
        },
    }


def _stats(values: Sequence[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
        "median": float(np.median(a)),
        "min": float(a.min()),
        "max": float(a.max()),
    }


def summarize_condition(
    records: Sequence[RepetitionRecord], window: int, threshold: float
) -> dict[str, Any]:
    """Everything ``results.json`` says about one condition (its repetitions pooled)."""
    conv = [convergence(r, window, threshold) for r in records]
    unconverged = [r.rep for r, c in zip(records, conv, strict=True) if not c["converged"]]
    tests = [r.test for r in records]
    whole = {
        k: sum(sum(e.interventions.get(k, 0) for e in r.episodes) for r in records) for k in KINDS
    }
    until = {k: sum(c["interventions"][k] for c in conv) for k in KINDS}
    name = records[0].condition
    return {
        "label": EXPERIMENT_CONDITIONS[name].label,
        "repetitions": len(records),
        "episodes_per_repetition": len(records[0].episodes),
        "converged": len(records) - len(unconverged),
        "unconverged_reps": unconverged,
        "lower_bound": bool(unconverged),
        "episodes_to_converge": float(np.mean([c["episode"] for c in conv])),
        "episodes_to_converge_stats": _stats([c["episode"] for c in conv]),
        "total_robot_time_s": float(np.mean([c["robot_time"] for c in conv])),
        "robot_time_stats": _stats([c["robot_time"] for c in conv]),
        "episodes_robot_time_s": float(np.mean([c["episodes_robot_time"] for c in conv])),
        "waiting_robot_time_s": float(np.mean([c["waiting_time"] for c in conv])),
        "motion_robot_time_s": float(np.mean([c["robot_time"] - c["waiting_time"] for c in conv])),
        "moving_success": {
            "definition": "training episodes' moving success stays >= threshold (before)",
            "converged": sum(c["moving"]["converged"] for c in conv),
            "episodes_to_converge": float(np.mean([c["moving"]["episode"] for c in conv])),
            "robot_time_s": float(np.mean([c["moving"]["robot_time"] for c in conv])),
        },
        "demo_time_s": float(np.mean([c["demo_time"] for c in conv])),
        "simulation_time_s": float(np.mean([c["simulation_time"] for c in conv])),
        "simulation_wall_until_convergence_s": float(np.mean([c["simulation_wall"] for c in conv])),
        "table2_total_s": float(np.mean([c["total_time"] for c in conv])),
        "run_robot_time_s": float(
            np.mean([sum(e.robot_time for e in r.episodes) for r in records])
        ),
        "run_waiting_robot_time_s": float(
            np.mean([sum(e.waiting_time for e in r.episodes) for r in records])
        ),
        "run_simulation_time_s": float(np.mean([r.simulation_time for r in records])),
        "simulation_wall_s": float(np.mean([r.simulation_wall for r in records])),
        "test": {
            "episodes": int(sum(t.episodes for t in tests)),
            "success": float(np.mean([t.success for t in tests])),
            "incomplete": float(np.mean([t.incomplete for t in tests])),
            "failed": float(np.mean([t.failed for t in tests])),
            "min_success": float(min(t.success for t in tests)),
            "mean_steps": float(np.mean([t.mean_steps for t in tests])),
        },
        "interventions": {
            "whole_run": whole,
            "until_convergence": until,
            "per_repetition_until_convergence": _stats(
                [sum(c["interventions"][k] for k in KINDS) for c in conv]
            ),
        },
        "wall_time_s": float(sum(r.wall_time for r in records)),
        "cpu_time_s": float(sum(r.cpu_time for r in records)),
        "per_repetition": [
            {
                "rep": r.rep,
                "seed": r.seed,
                **{k: v for k, v in c.items() if k not in ("interventions", "moving")},
                "test_success": r.test.success,
                "wall_time_s": r.wall_time,
            }
            for r, c in zip(records, conv, strict=True)
        ],
    }


def intervention_analysis(conditions: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Shares of commands and qualifiers, and interventions with and without demonstrations.

    Shares count what the teacher said of its own accord (commands, qualifiers); answers to
    the robot's questions in unseen r-states (``asked``) are reported apart, and also in a
    second share that counts them as the commands they are.
    """
    out: dict[str, Any] = {"by_condition": {}}
    for name, summary in conditions.items():
        counts = summary["interventions"]["whole_run"]
        said = counts["command"] + counts["qualifier"]
        if said + counts["asked"] == 0:
            continue
        reps = summary["repetitions"]
        until = summary["interventions"]["until_convergence"]
        own = [k for k in KINDS if k != "asked"]
        out["by_condition"][name] = {
            "counts": counts,
            "command_share": counts["command"] / said if said else 0.0,
            "qualifier_share": counts["qualifier"] / said if said else 0.0,
            "command_share_with_answers": (counts["command"] + counts["asked"])
            / (said + counts["asked"]),
            "per_repetition_whole_run": sum(counts.values()) / reps,
            "per_repetition_until_convergence": sum(until.values()) / reps,
            "per_episode": sum(counts.values()) / (reps * summary["episodes_per_repetition"]),
            # What the teacher said unasked (the paper's interventions), apart from answers.
            "unasked_per_repetition_whole_run": sum(counts[k] for k in own) / reps,
            "unasked_per_repetition_until_convergence": sum(until[k] for k in own) / reps,
        }
    by = out["by_condition"]
    pairs = [(with_, "rl-fb") for with_ in ("hd-rl-fb", "hd-s-rl-fb") if with_ in by]
    if "rl-fb" in by:
        out["with_vs_without_demonstrations"] = {
            with_: {
                "without": without,
                "ratio_until_convergence": _ratio(
                    by[with_]["per_repetition_until_convergence"],
                    by[without]["per_repetition_until_convergence"],
                ),
                "ratio_per_episode": _ratio(by[with_]["per_episode"], by[without]["per_episode"]),
                "unasked_ratio_until_convergence": _ratio(
                    by[with_]["unasked_per_repetition_until_convergence"],
                    by[without]["unasked_per_repetition_until_convergence"],
                ),
                "unasked_ratio_whole_run": _ratio(
                    by[with_]["unasked_per_repetition_whole_run"],
                    by[without]["unasked_per_repetition_whole_run"],
                ),
            }
            for with_, without in pairs
        }
    return out


def _ratio(a: float, b: float) -> float | None:
    return a / b if b else None


def speedup(conditions: dict[str, dict[str, Any]], paper: bool = True) -> dict[str, Any]:
    """Robot time to convergence of RL over that of HD + S + RL + FB, and what bounds it (with
    ``paper``, the paper's own ratios beside them).

    With unconverged RL repetitions the RL time is a lower bound, so the ratio is one too; with
    unconverged HD + S + RL + FB repetitions its time is a lower bound and the ratio has none;
    when HD + S + RL + FB needed no robot time at all the robot-time ratio is None (unbounded).
    Beside the ratio: the same without the robot's waits for its teacher, and with the
    definition of convergence used before (the training episodes' moving success).
    """
    if "rl" not in conditions or "hd-s-rl-fb" not in conditions:
        return {}
    rl, fb = conditions["rl"], conditions["hd-s-rl-fb"]
    if fb["lower_bound"]:
        bound = "no bound: HD + S + RL + FB did not always converge"
    elif not fb["total_robot_time_s"]:
        # Its policy reached the threshold on the demonstrations and the simulator alone: there
        # is no robot time to divide by, and the Table 2 totals carry the comparison.
        bound = "HD + S + RL + FB converged before its first real episode in every repetition"
    elif rl["lower_bound"]:
        bound = "a lower bound: RL did not always converge"
    else:
        bound = "every repetition of both converged"
    return {
        "robot_time": _ratio(rl["total_robot_time_s"], fb["total_robot_time_s"]),
        "table2_total": _ratio(rl["table2_total_s"], fb["table2_total_s"]),
        "episodes": _ratio(rl["episodes_to_converge"], fb["episodes_to_converge"]),
        "without_waiting": _ratio(rl["motion_robot_time_s"], fb["motion_robot_time_s"]),
        "moving_success": _ratio(
            rl["moving_success"]["robot_time_s"], fb["moving_success"]["robot_time_s"]
        ),
        "bound": bound,
        **({"paper_total": PAPER["ratio_total"], "paper_rl": PAPER["ratio_rl"]} if paper else {}),
    }


def summarize(
    config: PaperConfig,
    records: Sequence[RepetitionRecord],
    wall_time: float | None = None,
    paper_figures: bool = True,
) -> dict[str, Any]:
    """What ``results.json`` holds; ``paper_figures``: the task is the paper's, whose published
    figures (its Table 2, test, speed-ups) are set beside ours (another task's has none)."""
    by: dict[str, list[RepetitionRecord]] = {}
    for r in records:
        by.setdefault(r.condition, []).append(r)
    conditions = {
        name: summarize_condition(rs, config.window, config.threshold) for name, rs in by.items()
    }
    return {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "config": {**config.identity(), "reps": config.reps, "backend": config.backend},
        # Which code made the repetitions: numbers from a learner being tuned must be traceable.
        "code": [
            json.loads(t) for t in sorted({json.dumps(r.code, sort_keys=True) for r in records})
        ],
        "convergence": {
            "threshold": config.threshold,
            "snapshot_every": config.snapshot_every,
            "snapshot_tasks": config.snapshot_tasks,
            "horizon": config.episodes,
            "definition": (
                f"the policy's own: a snapshot of the policy before the first real episode and "
                f"every {config.snapshot_every} after, each scored greedily with no teacher on "
                f"the same {config.snapshot_tasks} held-out tasks; converged at the first "
                f"snapshot from which every later one reaches {config.threshold:.0%}, over "
                f"{config.episodes} real episodes in every condition; robot time to convergence "
                "= the demonstrations' and the real episodes' robot time before it, on one "
                "clock (motion at the teaching speed, a demonstration's too, and every second "
                "the robot waited for its teacher); "
                "unconverged repetitions count with their whole run and make the mean a lower "
                "bound"
            ),
        },
        "conditions": conditions,
        "speedup": speedup(conditions, paper_figures),
        "interventions": intervention_analysis(conditions),
        "wall_time_s": wall_time,
        "repetitions_wall_s": float(sum(r.wall_time for r in records)),
        "repetitions_cpu_s": float(sum(r.cpu_time for r in records)),
        **({"paper": PAPER} if paper_figures else {}),
        "curves": figure_series(by),
    }


def _smooth(values: np.ndarray, width: int) -> np.ndarray:
    """Trailing moving average (the first points average what there is)."""
    c = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - width, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def figure_series(by: dict[str, list[RepetitionRecord]]) -> dict[str, Any]:
    """Figure 5's curves: per condition, mean and std over repetitions of the smoothed
    accumulated reward and robot time of every training episode, and the policy snapshots'
    greedy success against the robot time before them."""
    out: dict[str, Any] = {}
    for name, records in by.items():
        n = min(len(r.episodes) for r in records)
        series: dict[str, Any] = {"smoothing": SMOOTHING}
        for key in ("reward", "robot_time"):
            rows = np.array(
                [
                    _smooth(np.array([getattr(e, key) for e in r.episodes[:n]], float), SMOOTHING)
                    for r in records
                ]
            )
            series[key] = {
                "mean": [round(float(v), 4) for v in rows.mean(axis=0)],
                "std": [round(float(v), 4) for v in rows.std(axis=0)],
            }
        k = min(len(r.snapshots) for r in records)
        series["snapshots"] = {
            "episode": [s.episode for s in records[0].snapshots[:k]],
            "robot_time": [  # the demonstrations' robot time first, as convergence counts it
                round(
                    float(
                        np.mean(
                            [
                                on_robot_clock(r.demo_time) + r.snapshots[i].robot_time
                                for r in records
                            ]
                        )
                    ),
                    3,
                )
                for i in range(k)
            ],
            "success": [
                round(float(np.mean([r.snapshots[i].success for r in records])), 4)
                for i in range(k)
            ],
            "success_std": [
                round(float(np.std([r.snapshots[i].success for r in records])), 4) for i in range(k)
            ],
        }
        out[name] = series
    return out
