"""The report of the paper's experiment: convergence, Figure 5, Table 2, tests, interventions.

Everything here is computed from the repetitions' records (:func:`run_repetition`), so the
definitions (convergence above all) can change without running anything again.

**Convergence.** The moving success rate at episode ``j`` is the share of successes among the
last ``window`` episodes up to ``j`` (fewer at the start of a run). A repetition has converged
at episode ``c``, the first episode from which that rate stays at or above ``threshold`` to the
end of the run. Its *robot time to convergence* is the robot time of real episodes 1..c; Table 2
adds the demonstrations' time and the simulated practice that came with those ``c`` episodes.
A repetition that never converges (its last rate is below the threshold) is flagged, counted
with its whole run (``c`` = all its episodes, all its robot time), never dropped: a mean over
repetitions that include one is then a lower bound, and is marked so.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.experiments.paper import EXPERIMENT_CONDITIONS, PAPER_CONDITIONS, PaperConfig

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


# -- convergence ---------------------------------------------------------------------------------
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


def convergence_episode(successes: Sequence[bool], window: int, threshold: float) -> int | None:
    """The episode (counted from 1) from which the moving success rate stays >= ``threshold``
    to the end of the run; None when the run ends below it (never converged).

    >>> convergence_episode([False, True, True, True], 2, 0.95)
    3
    >>> convergence_episode([True, True, False], 2, 0.95) is None
    True
    """
    rates = moving_success(successes, window)
    if not rates or rates[-1] < threshold - 1e-12:
        return None
    below = [j for j, r in enumerate(rates) if r < threshold - 1e-12]
    return below[-1] + 2 if below else 1


def first_reaching(successes: Sequence[bool], window: int, threshold: float) -> int | None:
    """The first episode (counted from 1) at which a *full* window of the last ``window``
    episodes reaches ``threshold``; None if none does. A looser figure than
    :func:`convergence_episode` (it may drop below again), and never below ``window``.

    >>> first_reaching([False] * 5 + [True] * 20, 20, 0.95)
    25
    """
    rates = moving_success(successes, window)
    for j in range(window - 1, len(rates)):
        if rates[j] >= threshold - 1e-12:
            return j + 1
    return None


def convergence(record: dict[str, Any], window: int, threshold: float) -> dict[str, Any]:
    """The convergence of one repetition: when, and the time it took on every clock.

    The simulated practice up to episode ``c`` is the run's practice times ``c / n`` (on both
    clocks): the practice after every real episode has the same robot-time budget. Table 2's
    total counts the practice's wall time, as the paper's does: it is time the robot waits.
    """
    episodes = record["episodes"]
    n = len(episodes)
    c = convergence_episode([e["success"] for e in episodes], window, threshold)
    upto = c if c is not None else n
    robot = float(sum(e["robot_time"] for e in episodes[:upto]))
    share = upto / n if n else 0.0
    simulation = float(record["simulation_time"]) * share
    simulation_wall = float(record["simulation_wall"]) * share
    interventions = {k: sum(e["interventions"].get(k, 0) for e in episodes[:upto]) for k in KINDS}
    return {
        "converged": c is not None,
        "episode": upto,
        "episodes_run": n,
        "robot_time": robot,
        "simulation_time": simulation,
        "simulation_wall": simulation_wall,
        "demo_time": float(record["demo_time"]),
        "total_time": float(record["demo_time"]) + simulation_wall + robot,
        "interventions": interventions,
    }


# -- aggregation ---------------------------------------------------------------------------------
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
    records: Sequence[dict[str, Any]], window: int, threshold: float
) -> dict[str, Any]:
    """Everything ``results.json`` says about one condition (its repetitions pooled)."""
    conv = [convergence(r, window, threshold) for r in records]
    unconverged = [r["rep"] for r, c in zip(records, conv, strict=True) if not c["converged"]]
    tests = [r["test"] for r in records]
    whole = {
        k: sum(sum(e["interventions"].get(k, 0) for e in r["episodes"]) for r in records)
        for k in KINDS
    }
    until = {k: sum(c["interventions"][k] for c in conv) for k in KINDS}
    name = records[0]["condition"]
    return {
        "label": EXPERIMENT_CONDITIONS[name].label,
        "repetitions": len(records),
        "episodes_per_repetition": len(records[0]["episodes"]),
        "converged": len(records) - len(unconverged),
        "unconverged_reps": unconverged,
        "lower_bound": bool(unconverged),
        "episodes_to_converge": float(np.mean([c["episode"] for c in conv])),
        "episodes_to_converge_stats": _stats([c["episode"] for c in conv]),
        "total_robot_time_s": float(np.mean([c["robot_time"] for c in conv])),
        "robot_time_stats": _stats([c["robot_time"] for c in conv]),
        "demo_time_s": float(np.mean([c["demo_time"] for c in conv])),
        "simulation_time_s": float(np.mean([c["simulation_time"] for c in conv])),
        "simulation_wall_until_convergence_s": float(np.mean([c["simulation_wall"] for c in conv])),
        "table2_total_s": float(np.mean([c["total_time"] for c in conv])),
        "run_robot_time_s": float(
            np.mean([sum(e["robot_time"] for e in r["episodes"]) for r in records])
        ),
        "run_simulation_time_s": float(np.mean([r["simulation_time"] for r in records])),
        "simulation_wall_s": float(np.mean([r["simulation_wall"] for r in records])),
        "test": {
            "episodes": int(sum(t["episodes"] for t in tests)),
            "success": float(np.mean([t["success"] for t in tests])),
            "incomplete": float(np.mean([t["incomplete"] for t in tests])),
            "failed": float(np.mean([t["failed"] for t in tests])),
            "min_success": float(min(t["success"] for t in tests)),
            "mean_steps": float(np.mean([t["mean_steps"] for t in tests])),
        },
        "interventions": {
            "whole_run": whole,
            "until_convergence": until,
            "per_repetition_until_convergence": _stats(
                [sum(c["interventions"][k] for k in KINDS) for c in conv]
            ),
        },
        "wall_time_s": float(sum(r["wall_time"] for r in records)),
        "cpu_time_s": float(sum(r["cpu_time"] for r in records))
        if all("cpu_time" in r for r in records)
        else None,
        "per_repetition": [
            {
                "rep": r["rep"],
                "seed": r["seed"],
                **{k: v for k, v in c.items() if k != "interventions"},
                "test_success": r["test"]["success"],
                "wall_time_s": r["wall_time"],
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


def speedup(conditions: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Robot time to convergence of RL over that of HD + S + RL + FB, and what bounds it.

    With unconverged RL repetitions the RL time is a lower bound, so the ratio is one too; with
    unconverged HD + S + RL + FB repetitions its time is a lower bound and the ratio has none.
    """
    if "rl" not in conditions or "hd-s-rl-fb" not in conditions:
        return {}
    rl, fb = conditions["rl"], conditions["hd-s-rl-fb"]
    if fb["lower_bound"]:
        bound = "no bound: HD + S + RL + FB did not always converge"
    elif rl["lower_bound"]:
        bound = "a lower bound: RL did not always converge"
    else:
        bound = "exact"
    return {
        "robot_time": _ratio(rl["total_robot_time_s"], fb["total_robot_time_s"]),
        "table2_total": _ratio(rl["table2_total_s"], fb["table2_total_s"]),
        "episodes": _ratio(rl["episodes_to_converge"], fb["episodes_to_converge"]),
        "bound": bound,
        "paper_total": PAPER["ratio_total"],
        "paper_rl": PAPER["ratio_rl"],
    }


def summarize(
    config: PaperConfig, records: Sequence[dict[str, Any]], wall_time: float | None = None
) -> dict[str, Any]:
    """What ``results.json`` holds."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault(r["condition"], []).append(r)
    conditions = {
        name: summarize_condition(rs, config.window, config.threshold) for name, rs in by.items()
    }
    return {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "config": {**config.identity(), "reps": config.reps, "backend": config.backend},
        # Which code made the repetitions: numbers from a learner being tuned must be traceable.
        "code": [
            json.loads(t)
            for t in sorted({json.dumps(r.get("code", {}), sort_keys=True) for r in records})
        ],
        "convergence": {
            "window": config.window,
            "threshold": config.threshold,
            "definition": (
                f"first episode from which the success rate of the last {config.window} "
                f"episodes stays >= {config.threshold:.0%} to the end of the run; robot time "
                "to convergence = robot time of real episodes up to it; unconverged repetitions "
                "count with their whole run and make the mean a lower bound"
            ),
        },
        "conditions": conditions,
        "speedup": speedup(conditions),
        "interventions": intervention_analysis(conditions),
        "wall_time_s": wall_time,
        "repetitions_wall_s": float(sum(r["wall_time"] for r in records)),
        "repetitions_cpu_s": float(sum(r["cpu_time"] for r in records))
        if all("cpu_time" in r for r in records)
        else None,
        "paper": PAPER,
        "curves": figure_series(by),
    }


# -- Figure 5 ------------------------------------------------------------------------------------
def _smooth(values: np.ndarray, width: int) -> np.ndarray:
    """Trailing moving average (the first points average what there is)."""
    c = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - width, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def figure_series(by: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Figure 5's curves: per condition, mean and std over repetitions of the smoothed
    accumulated reward and robot time of every episode."""
    out: dict[str, Any] = {}
    for name, records in by.items():
        n = min(len(r["episodes"]) for r in records)
        series: dict[str, Any] = {"smoothing": SMOOTHING}
        for key in ("reward", "robot_time"):
            rows = np.array(
                [
                    _smooth(np.array([e[key] for e in r["episodes"][:n]], float), SMOOTHING)
                    for r in records
                ]
            )
            series[key] = {
                "mean": [round(float(v), 4) for v in rows.mean(axis=0)],
                "std": [round(float(v), 4) for v in rows.std(axis=0)],
            }
        out[name] = series
    return out


def plot_figure5(curves: dict[str, Any], path: Path) -> Path:
    """Accumulated reward (top) and time (bottom) per episode, one line per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for name in EXPERIMENT_CONDITIONS:
        if name not in curves or EXPERIMENT_CONDITIONS[name].analysis_only:
            continue
        label = EXPERIMENT_CONDITIONS[name].label
        for ax, key in ((top, "reward"), (bottom, "robot_time")):
            mean = np.array(curves[name][key]["mean"])
            std = np.array(curves[name][key]["std"])
            x = np.arange(1, len(mean) + 1)
            (line,) = ax.plot(x, mean, label=label, linewidth=1.4)
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.15)
    top.set_ylabel("accumulated reward")
    bottom.set_ylabel("robot time per episode (s)")
    bottom.set_xlabel("episode")
    top.legend(loc="lower right")
    top.set_title(
        f"Performance of the conditions (mean ± std over repetitions, {SMOOTHING}-episode average)"
    )
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# -- tables --------------------------------------------------------------------------------------
def _seconds(value: float, bound: bool = False) -> str:
    return f"{'≥ ' if bound else ''}{value:,.1f}"


def table2_markdown(results: dict[str, Any]) -> str:
    """Table 2: demonstration, simulation, RL robot time and their total, until convergence."""
    lines = [
        "| Condition | Demos (s) | Sim. (s) | Sim. robot (s) | RL (s) | Total (s) | Episodes "
        "| Converged | Paper demos | Paper sim. | Paper RL | Paper total |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name in PAPER_CONDITIONS:
        c = results["conditions"].get(name)
        if c is None:
            continue
        p = PAPER["table2"][name]
        b = c["lower_bound"]
        lines.append(
            f"| {c['label']} | {c['demo_time_s']:.1f} "
            f"| {c['simulation_wall_until_convergence_s']:.1f} | {c['simulation_time_s']:.1f} "
            f"| {_seconds(c['total_robot_time_s'], b)} | {_seconds(c['table2_total_s'], b)} "
            f"| {'≥ ' if b else ''}{c['episodes_to_converge']:.1f} "
            f"| {c['converged']}/{c['repetitions']} "
            f"| {p['demos']:.0f} | {p['simulation']:.1f} | {p['rl']:,.0f} | {p['total']:,.0f} |"
        )
    return "\n".join(lines) + "\n"


def tests_markdown(results: dict[str, Any]) -> str:
    """The test of every final policy on unseen random tasks."""
    lines = [
        "| Condition | Tests | Success | Incomplete | Failed | Worst repetition | Mean steps |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name in EXPERIMENT_CONDITIONS:
        c = results["conditions"].get(name)
        if c is None:
            continue
        t = c["test"]
        lines.append(
            f"| {c['label']} | {t['episodes']} | {t['success']:.1%} | {t['incomplete']:.1%} "
            f"| {t['failed']:.1%} | {t['min_success']:.0%} | {t['mean_steps']:.1f} |"
        )
    p = PAPER["test"]
    lines.append(
        f"| *paper (full system)* | 100 | {p['success']:.0%} | {p['incomplete']:.0%} "
        f"| {p['failed']:.0%} | | |"
    )
    return "\n".join(lines) + "\n"


def interventions_markdown(results: dict[str, Any]) -> str:
    """Who said what: shares of commands and qualifiers, with and without demonstrations."""
    analysis = results["interventions"]
    lines = [
        "| Condition | Commands | Qualifiers | Control | Unheard | Answers to questions "
        "| Command share | Qualifier share | Per rep. until conv. | Unasked, per rep. until conv. "
        "| Per episode |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, a in analysis["by_condition"].items():
        k = a["counts"]
        lines.append(
            f"| {EXPERIMENT_CONDITIONS[name].label} | {k['command']} | {k['qualifier']} "
            f"| {k['control']} | {k['unknown']} | {k['asked']} | {a['command_share']:.0%} "
            f"| {a['qualifier_share']:.0%} | {a['per_repetition_until_convergence']:.1f} "
            f"| {a['unasked_per_repetition_until_convergence']:.1f} | {a['per_episode']:.2f} |"
        )
    lines.append("| *paper* | | | | | | 60% | 40% | | | |")
    text = "\n".join(lines) + "\n"
    for with_, w in analysis.get("with_vs_without_demonstrations", {}).items():
        r1, r2 = w["ratio_until_convergence"], w["ratio_per_episode"]
        r3, r4 = w["unasked_ratio_until_convergence"], w["unasked_ratio_whole_run"]
        a, b = EXPERIMENT_CONDITIONS[with_].label, EXPERIMENT_CONDITIONS[w["without"]].label
        text += (
            f"\n{a} over {b}"
            f": interventions until convergence x{_fmt(r1)}, per episode x{_fmt(r2)}; unasked "
            f"ones until convergence x{_fmt(r3)}, over the whole run x{_fmt(r4)} "
            "(paper: about x0.5).\n"
        )
    return text


def _fmt(value: float | None) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.2f}"


def report_markdown(config: PaperConfig, results: dict[str, Any]) -> str:
    """``report.md``: the figure, the tables, the paper's numbers beside ours, the definitions."""
    s = results["speedup"]
    wall = results["wall_time_s"]
    parts = [
        "# Reproduction of the paper's experiment (section 4)\n",
        f"{config.reps} repetitions per condition on `{config.env}`, seed {config.seed}; "
        f"{config.rl_episodes} real episodes per repetition of RL alone, {config.episodes} of "
        f"every other condition ({config.demos} scripted, noisy demonstrations in those with "
        "demonstrations); "
        f"{config.simulation_seconds:g} s of simulated practice (kinematic simulator, robot "
        f"clock) after every real episode in the S conditions; every final policy tested on "
        f"{config.test_episodes} random tasks no training run saw.\n",
        "## Convergence\n",
        results["convergence"]["definition"].capitalize() + ". In Table 2, *RL* is that robot "
        "time; *Sim.* the wall time of the simulated practice that came with those episodes "
        "(the time the robot waits for it, as in the paper) and *Sim. robot* the simulated "
        "robot seconds practised; *Demos* the demonstrations' own duration (scripted, noisy "
        "demonstrations in the kinematic simulator, not a person's 5 minutes); *Total* = Demos "
        "+ Sim. + RL. Times are means over repetitions; ≥ marks a mean that includes "
        "unconverged repetitions (counted with their whole run).\n",
        "## Table 2: training time until convergence\n",
        table2_markdown(results),
    ]
    if s:
        parts.append(
            f"\n**RL / HD + S + RL + FB**: robot time x{_fmt(s['robot_time'])} "
            f"({s['bound']}), Table 2 totals x{_fmt(s['table2_total'])}, episodes "
            f"x{_fmt(s['episodes'])}; the paper: x{s['paper_rl']:.2f} on RL time, "
            f"x{s['paper_total']:.2f} on totals.\n"
        )
    parts += [
        "\n## Figure 5\n",
        "![Figure 5](figure5.png)\n",
        "## Test of the final policies\n",
        tests_markdown(results),
        "\nSuccess: the object is placed at its goal; incomplete: the gripper reached the "
        "object and the goal but the object was not placed (not grasped, or dropped); failed: "
        "it did not reach them. Means over repetitions of each policy's share of its tests.\n",
        "\n## Interventions\n",
        interventions_markdown(results),
        "\nCommands and qualifiers are what the simulated teacher said of its own accord; "
        "answers to questions are its replies when the robot asked what to do in an r-state "
        "never seen before (commands too, counted apart).\n",
    ]
    if wall is not None:
        text = (
            f"\nWall time of the experiment: {wall / 60:.1f} min (the runs of it that ran "
            f"repetitions; this one on {config.workers} workers); the repetitions took "
            f"{results['repetitions_wall_s'] / 60:.1f} min of wall time in all"
        )
        if results["repetitions_cpu_s"] is not None:
            text += (
                f" and {results['repetitions_cpu_s'] / 60:.1f} min of CPU time (CPU time / "
                "workers is the wall time on an otherwise idle machine)"
            )
        parts.append(text + ".\n")
    return "\n".join(parts)


def write_report(
    config: PaperConfig, records: Sequence[dict[str, Any]], wall_time: float | None = None
) -> dict[str, Any]:
    """Write ``figure5.png``, ``table2.md``, ``tests.md``, ``interventions.md``, ``report.md``,
    ``results.json`` and the final policies (``policies/``) to ``config.out``; return the
    results."""
    from teachrl.storage.files import write_json_atomic

    out = config.out
    results = summarize(config, records, wall_time)
    plot_figure5(results["curves"], out / "figure5.png")
    (out / "table2.md").write_text(table2_markdown(results), encoding="utf-8")
    (out / "tests.md").write_text(tests_markdown(results), encoding="utf-8")
    (out / "interventions.md").write_text(interventions_markdown(results), encoding="utf-8")
    (out / "report.md").write_text(report_markdown(config, results), encoding="utf-8")
    for record in records:
        if "policy" in record:
            name = f"{record['condition']}-{record['rep']:02d}.json"
            write_json_atomic(out / "policies" / name, record["policy"])
    write_json_atomic(out / "results.json", json.loads(json.dumps(results, default=str)))
    return results
