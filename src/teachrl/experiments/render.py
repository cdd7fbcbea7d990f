"""The rendering of the paper's experiment report: Figure 5 and the markdown tables, from the
summary (:mod:`teachrl.experiments.summary`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.experiments.paper import (
    ANALYSIS_CONDITIONS,
    EXPERIMENT_CONDITIONS,
    PAPER_CONDITIONS,
    PaperConfig,
)
from teachrl.experiments.summary import PAPER, SMOOTHING
from teachrl.tasks.base import Task


def plot_figure5(curves: dict[str, Any], path: Path) -> Path:
    """The policy snapshots' greedy success against robot time (top, what convergence is
    judged on), and the training episodes' accumulated reward and robot time (the paper's two
    panels), one line per paper condition (the analysis conditions, RL + FB, are in the tables
    only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 10))
    policy = fig.add_subplot(3, 1, 1)
    top = fig.add_subplot(3, 1, 2)
    bottom = fig.add_subplot(3, 1, 3, sharex=top)
    for name in EXPERIMENT_CONDITIONS:
        if name not in curves or name in ANALYSIS_CONDITIONS:
            continue
        snaps = curves[name].get("snapshots")
        if not snaps:
            continue
        t = np.array(snaps["robot_time"])
        mean, std = np.array(snaps["success"]), np.array(snaps["success_std"])
        (line,) = policy.plot(t, mean, marker=".", label=EXPERIMENT_CONDITIONS[name].label)
        policy.fill_between(t, mean - std, mean + std, color=line.get_color(), alpha=0.15)
    policy.axhline(0.95, color="grey", linestyle=":", linewidth=1)
    policy.set_xscale("symlog", linthresh=10.0)  # the first snapshot is at 0 s
    policy.set_xlim(left=0.0)
    policy.set_xlabel("robot time before the snapshot (s, waits included)")
    policy.set_ylabel("policy success, held-out")
    policy.set_title("Policy snapshots, greedy, no teacher (mean ± std over repetitions)")
    if policy.get_legend_handles_labels()[0]:  # a run with no snapshots plots no curve
        policy.legend(loc="lower right")
    policy.grid(alpha=0.3)
    for name in EXPERIMENT_CONDITIONS:
        if name not in curves or name in ANALYSIS_CONDITIONS:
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
    bottom.set_xlabel("training episode")
    top.set_title(f"Training episodes, teacher included (mean ± std, {SMOOTHING}-episode average)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _seconds(value: float, bound: bool = False) -> str:
    return f"{'≥ ' if bound else ''}{value:,.1f}"


def table2_markdown(results: dict[str, Any], paper: bool) -> str:
    """Table 2: demonstration, simulation, RL robot time and their total, until convergence;
    with ``paper``, the paper's own figures beside them (they are of pick-and-place). The
    demonstrations and the real episodes are on the robot clock, the practice on the wall clock
    (Sim.) and the simulator's (Sim. robot, not in the total)."""
    lines = [
        "| Condition | Demos (s) | Sim. (s) | Sim. robot (s) | RL (s) | Wait (s) | Total (s) "
        "| Episodes | Converged |"
        + (" Paper demos | Paper sim. | Paper RL | Paper total |" if paper else ""),
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|" + ("---:|---:|---:|---:|" if paper else ""),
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
            f"| {_seconds(c['episodes_robot_time_s'], b)} | {c['waiting_robot_time_s']:.1f} "
            f"| {_seconds(c['table2_total_s'], b)} "
            f"| {'≥ ' if b else ''}{c['episodes_to_converge']:.1f} "
            f"| {c['converged']}/{c['repetitions']} |"
            + (
                f" {p['demos']:.0f} | {p['simulation']:.1f} | {p['rl']:,.0f} | {p['total']:,.0f} |"
                if paper
                else ""
            )
        )
    return "\n".join(lines) + "\n"


def tests_markdown(results: dict[str, Any], paper: bool) -> str:
    """The test of every final policy on unseen random tasks (with ``paper``, the paper's)."""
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
    if paper:
        p = PAPER["test"]
        lines.append(
            f"| *paper (full system)* | 100 | {p['success']:.0%} | {p['incomplete']:.0%} "
            f"| {p['failed']:.0%} | | |"
        )
    return "\n".join(lines) + "\n"


def interventions_markdown(results: dict[str, Any], paper: bool = True) -> str:
    """Who said what: shares of commands and qualifiers, with and without demonstrations (with
    ``paper``, the paper's figures beside them: its are of pick-and-place)."""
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
    if paper:
        lines.append("| *paper* | | | | | | 60% | 40% | | | |")
    text = "\n".join(lines) + "\n"
    for with_, w in analysis.get("with_vs_without_demonstrations", {}).items():
        r1, r2 = w["ratio_until_convergence"], w["ratio_per_episode"]
        r3, r4 = w["unasked_ratio_until_convergence"], w["unasked_ratio_whole_run"]
        a, b = EXPERIMENT_CONDITIONS[with_].label, EXPERIMENT_CONDITIONS[w["without"]].label
        text += (
            f"\n{a} over {b}"
            f": interventions until convergence x{_fmt(r1)}, per episode x{_fmt(r2)}; unasked "
            f"ones until convergence x{_fmt(r3)}, over the whole run x{_fmt(r4)}"
            + (" (paper: about x0.5).\n" if paper else ".\n")
        )
    return text


def _fmt(value: float | None) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.2f}"


def ratio_text(ratio: float | None) -> str:
    """A speed-up; None is a ratio over nothing (the full system took none of that time)."""
    return "unbounded" if ratio is None else f"x{_fmt(ratio)}"


def report_markdown(config: PaperConfig, results: dict[str, Any], task: Task) -> str:
    """``report.md``: the figure, the tables, the definitions, in the words of ``task`` (the
    experiment's), and the paper's numbers beside ours where they are of that task."""
    s = results["speedup"]
    wall = results["wall_time_s"]
    first_practice = config.first_practice()
    parts = [
        "# Reproduction of the paper's experiment (section 4)\n",
        f"{config.reps} repetitions per condition on `{config.env}`, seed {config.seed}; "
        f"{config.episodes} real episodes per repetition of every condition ({config.demos} "
        "scripted, noisy demonstrations in those with demonstrations), on one robot clock "
        "(the robot moves at the teaching speed in every condition, and waiting for the "
        "teacher is robot time); "
        f"{config.simulation_seconds:g} s of simulated practice ({task.simulator} simulator, "
        "the simulator's clock) after every real episode in the S conditions, and "
        f"{first_practice:g} s before the first; every final policy "
        f"tested on {config.test_episodes} random tasks no training run saw.\n",
        "## Convergence\n",
        "Convergence is " + results["convergence"]["definition"] + ". In Table 2, *RL* is the "
        "real episodes' part of that robot time, of which *Wait* the robot spent standing still "
        "for its teacher; *Sim.* "
        "the wall time of the simulated practice that came with those episodes, the practice "
        "before the first real episode included (the time the "
        "robot waits for it, as in the paper) and *Sim. robot* the simulated "
        "robot seconds practised; *Demos* the demonstrations on the robot clock (scripted, "
        f"noisy demonstrations in the {task.simulator} simulator, their motion at the teaching "
        "speed, as a person moving the robot would go; not the paper's 5 minutes of a person); "
        "*Total* = Demos + Sim. + RL. Times are means over repetitions; ≥ marks a mean that "
        "includes unconverged repetitions (counted with their whole run).\n",
        "## Table 2: training time until convergence\n",
        table2_markdown(results, task.paper_figures),
    ]
    if s:
        parts.append(
            f"\n**RL / HD + S + RL + FB**: robot time {ratio_text(s['robot_time'])} "
            f"({s['bound']}), Table 2 totals {ratio_text(s['table2_total'])}, episodes "
            f"{ratio_text(s['episodes'])}"
            + (
                f"; the paper: x{s['paper_rl']:.2f} on RL time, x{s['paper_total']:.2f} on totals"
                if task.paper_figures
                else ""
            )
            + ". Without the robot's waits for its teacher "
            f"the robot-time ratio would be {ratio_text(s['without_waiting'])}; with the "
            "definition of convergence used before (the training episodes' moving success, the "
            f"teacher's commanded successes included) {ratio_text(s['moving_success'])}.\n"
        )
    parts += [
        "\n## Figure 5\n",
        "![Figure 5](figure5.png)\n",
        "## Test of the final policies\n",
        tests_markdown(results, task.paper_figures),
        f"\n{task.outcomes} Means over repetitions of each policy's share of its tests.\n",
        "\n## Interventions\n",
        interventions_markdown(results, task.paper_figures),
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
