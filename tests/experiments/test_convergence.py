"""Convergence on hand-made series: the policy's own snapshots decide it, to the snapshot."""

from __future__ import annotations

import dataclasses

import pytest

from teachrl.experiments.metrics import (
    moving_convergence,
    moving_success,
    policy_convergence,
    ratio_interval,
    snapshot_convergence,
)
from teachrl.experiments.records import (
    EpisodeRecord,
    RecordError,
    RepetitionRecord,
    SnapshotRecord,
    TestRecord,
)
from teachrl.experiments.summary import convergence, speedup


def test_the_first_snapshot_from_which_every_later_one_reaches_the_threshold() -> None:
    assert policy_convergence([0.1, 0.5, 0.96, 0.97, 1.0]) == 2
    assert policy_convergence([1.0, 1.0, 1.0]) == 0
    # A dip after reaching it: convergence is after the dip.
    assert policy_convergence([0.2, 0.97, 1.0, 0.93, 0.96, 1.0]) == 4
    # Exactly at the threshold counts; just under does not.
    assert policy_convergence([0.5, 0.95, 0.95]) == 1
    assert policy_convergence([0.5, 0.95, 0.9499]) is None
    assert policy_convergence([]) is None


def _snapshots(scores: list[float], every: int = 10, per_episode: float = 3.0) -> list[dict]:
    return [
        {
            "episode": i * every,
            "robot_time": i * every * per_episode,
            "waiting_time": i * every * 0.5,
            "success": s,
        }
        for i, s in enumerate(scores)
    ]


def test_robot_time_is_that_before_the_converged_snapshot_and_unconverged_runs_count_whole():
    c = snapshot_convergence(_snapshots([0.0, 0.4, 0.97, 1.0]))
    assert (c["converged"], c["episode"]) == (True, 20)
    assert c["robot_time"] == pytest.approx(60.0)
    assert c["waiting_time"] == pytest.approx(10.0)
    c = snapshot_convergence(_snapshots([0.0, 0.97, 1.0, 0.8]))
    assert (c["converged"], c["episode"], c["robot_time"]) == (False, 30, pytest.approx(90.0))
    with pytest.raises(ValueError, match="snapshots"):
        snapshot_convergence([])


def test_a_teacher_driving_every_episode_is_no_convergence_unless_the_policy_converges():
    # Every training episode succeeds because the teacher commands the robot through it, but
    # the policy alone, scored on held-out tasks, stays poor until snapshot 4.
    episode = EpisodeRecord(
        150.0, 90.0, 4.0, 0.5, 0.1, 40, True, "success", {"command": 12, "asked": 4}
    )
    test = TestRecord(10, 1.0, 0.0, 0.0, 20.0, 3.0)

    def record(scores: list[float]) -> RepetitionRecord:
        snapshots = [
            SnapshotRecord(**s, incomplete=0.0, failed=1 - s["success"])
            for s in _snapshots(scores, per_episode=4.0)
        ]
        return RepetitionRecord(
            "hd-s-rl-fb", 0, 1, "kinematic", [episode] * 50, 5, 5.0, 100.0, 10.0, 300,
            snapshots, 40, test, 1.0, 1.0, 1.0,
        )  # fmt: skip

    c = convergence(record([0.1, 0.3, 0.5, 0.8, 0.97, 1.0]), window=20, threshold=0.95)
    assert c["moving"]["episode"] == 1  # the old definition: "converged at episode 1"
    assert (c["converged"], c["episode"]) == (True, 40)
    # The 5 s the demonstrations took at the simulator's speed are 20 s on the robot clock.
    assert c["robot_time"] == pytest.approx(20.0 + 160.0) and c["demo_time"] == 20.0
    assert c["episodes_robot_time"] == pytest.approx(160.0)
    assert c["simulation_time"] == pytest.approx(80.0)  # practice that came with 40 of 50
    assert c["simulation_wall"] == pytest.approx(8.0)
    assert c["total_time"] == pytest.approx(20.0 + 8.0 + 160.0)
    assert c["interventions"]["command"] == 12 * 40
    c = convergence(record([0.1, 0.3, 0.5, 0.8, 0.9, 0.9]), window=20, threshold=0.95)
    assert (c["converged"], c["episode"], c["robot_time"]) == (False, 50, pytest.approx(220.0))
    # 20 s of the practice (2 s of its wall time) came before the first episode: it counts
    # whole, and the rest is shared out by episodes (40 of 50), not counted twice.
    first = dataclasses.replace(
        record([0.1, 0.3, 0.5, 0.8, 0.97, 1.0]), first_practice_time=20.0, first_practice_wall=2.0
    )
    c = convergence(first, window=20, threshold=0.95)
    assert c["simulation_time"] == pytest.approx(20.0 + 80.0 * 40 / 50)
    assert c["simulation_wall"] == pytest.approx(2.0 + 8.0 * 40 / 50)
    assert c["total_time"] == pytest.approx(20.0 + 2.0 + 6.4 + 160.0)
    # A record written before the first practice existed reads it as none.
    old = first.to_dict()
    del old["first_practice_time"], old["first_practice_wall"]
    assert RepetitionRecord.from_dict(old).first_practice_time == 0.0


def test_moving_success_uses_what_there_is_at_the_start():
    assert moving_success([True, False, True, True, True], 3) == pytest.approx(
        [1.0, 0.5, 2 / 3, 2 / 3, 1.0]
    )


def test_the_definition_used_before_on_training_episodes():
    assert moving_convergence([True] * 30, 20, 0.95) == 1
    # A failure at episode 3: the full window at episode 20 is 19/20 = 95%.
    assert moving_convergence([True, True, False] + [True] * 40, 20, 0.95) == 20
    series = [True] * 50 + [False, False] + [True] * 30
    assert moving_convergence(series, 20, 0.95) == 71
    assert moving_convergence([True] * 30 + [False, False], 20, 0.95) is None


def test_a_hand_edited_record_is_named_not_a_traceback():
    good = {"episode": 0, "robot_time": 0.0, "waiting_time": 0.0, "success": 1.0,
            "incomplete": 0.0, "failed": 0.0}  # fmt: skip
    assert SnapshotRecord.from_dict(good).success == 1.0
    for bad, what in (
        ({**good, "success": "high"}, "'success' must be float"),
        ({k: v for k, v in good.items() if k != "episode"}, "'episode' is missing"),
        ({**good, "robot_time": float("nan")}, "finite"),
        ([good], "expected an object"),
    ):
        with pytest.raises(RecordError, match=what):
            SnapshotRecord.from_dict(bad)  # type: ignore[arg-type]


def _condition(robot_time: float, total: float, lower_bound: bool = False) -> dict[str, object]:
    return {
        "total_robot_time_s": robot_time,
        "table2_total_s": total,
        "episodes_to_converge": robot_time / 10,
        "motion_robot_time_s": robot_time,
        "moving_success": {"robot_time_s": robot_time},
        "lower_bound": lower_bound,
    }


def test_the_speed_up_says_so_when_the_full_system_needed_no_robot_time() -> None:
    ratio = speedup({"rl": _condition(1500.0, 1500.0), "hd-s-rl-fb": _condition(150.0, 250.0)})
    assert ratio["robot_time"] == pytest.approx(10.0) and ratio["table2_total"] == 6.0
    assert ratio["bound"] == "every repetition of both converged"
    # Converged on its demonstrations and practice alone: no finite robot-time ratio, and the
    # Table 2 totals (demonstrations and practice included) still compare.
    zero = speedup({"rl": _condition(1500.0, 1500.0), "hd-s-rl-fb": _condition(0.0, 100.0)})
    assert zero["robot_time"] is None and zero["table2_total"] == pytest.approx(15.0)
    assert "before its first real episode" in zero["bound"]
    unconverged = speedup(
        {"rl": _condition(1500.0, 1500.0), "hd-s-rl-fb": _condition(0.0, 100.0, True)}
    )
    assert unconverged["bound"].startswith("no bound")


def test_a_ratio_interval_is_the_spread_of_the_paired_seeds() -> None:
    # Every pair in the same proportion: nothing to spread.
    assert ratio_interval([10, 20, 30], [20, 40, 60]) == (0.5, 0.5)
    # Seeds that disagree: the interval holds the ratio of the means and widens with the spread.
    fb, rl = [5, 60, 15, 65, 20, 45], [35, 40, 50, 30, 45, 30]
    lo, hi = ratio_interval(fb, rl)
    assert lo is not None and hi is not None
    assert lo < sum(fb) / sum(rl) < hi
    narrow = ratio_interval([35, 40, 33, 38, 36, 37], rl)
    assert narrow[1] - narrow[0] < hi - lo  # type: ignore[operator]
    # The same seed gives the same interval.
    assert ratio_interval(fb, rl) == (lo, hi)


def test_a_ratio_interval_over_a_zero_has_no_upper_bound() -> None:
    # Resamples of only the zero-denominator run divide by nothing: no finite upper bound.
    lo, hi = ratio_interval([10, 10], [0, 20], level=0.99)
    assert hi is None and lo == 0.5
    with pytest.raises(ValueError, match="paired runs"):
        ratio_interval([1, 2], [1])
    with pytest.raises(ValueError, match="level"):
        ratio_interval([1], [1], level=1.0)


def _two_records() -> list[RepetitionRecord]:
    """Two repetitions: rep 0 converges at episode 40, rep 1 never (its whole 50 count)."""
    episode = EpisodeRecord(
        150.0, 90.0, 4.0, 0.5, 0.1, 40, True, "success", {"command": 12, "asked": 4}
    )
    test = TestRecord(10, 1.0, 0.0, 0.0, 20.0, 3.0)
    out = []
    for rep, scores in enumerate(([0.1, 0.3, 0.5, 0.8, 0.97, 1.0], [0.1, 0.3, 0.5, 0.8, 0.9, 0.9])):
        snapshots = [
            SnapshotRecord(**s, incomplete=0.0, failed=1 - s["success"])
            for s in _snapshots(scores, per_episode=4.0)
        ]
        out.append(RepetitionRecord(
            "hd-s-rl-fb", rep, rep, "kinematic", [episode] * 50, 5, 5.0, 100.0, 10.0, 300,
            snapshots, 40, test, 1.0, 1.0, 1.0,
        ))  # fmt: skip
    return out


def test_a_conditions_summary_counts_every_clock_up_to_convergence() -> None:
    from teachrl.experiments.summary import summarize_condition

    c = summarize_condition(_two_records(), window=20, threshold=0.95)
    assert (c["converged"], c["unconverged_reps"], c["lower_bound"]) == (1, [1], True)
    assert c["waiting_robot_time_s"] == pytest.approx((20.0 + 25.0) / 2)  # waits until conv.
    assert c["motion_robot_time_s"] == pytest.approx((160.0 + 195.0) / 2)  # robot - waits
    assert c["simulation_time_s"] == pytest.approx((80.0 + 100.0) / 2)  # practice until conv.
    # The old definition converges at episode 1: the demonstrations (20 s) + one episode.
    assert c["moving_success"]["robot_time_s"] == pytest.approx(20.0 + 4.0)


def test_table2_has_each_number_in_its_own_column() -> None:
    from teachrl.experiments.render import table2_markdown
    from teachrl.experiments.summary import summarize_condition

    c = summarize_condition(_two_records(), window=20, threshold=0.95)
    table = table2_markdown({"conditions": {"hd-s-rl-fb": c}}, paper=False)
    line = next(x for x in table.splitlines() if x.startswith("| HD + S + RL + FB |"))
    cells = [x.strip() for x in line.strip("|").split("|")][1:]
    # Demos | Sim. (wall) | Sim. robot | RL | Wait | Total | Episodes | Converged
    assert cells == ["20.0", "9.0", "90.0", "≥ 180.0", "22.5", "≥ 209.0", "≥ 45.0", "1/2"]


def test_interventions_until_convergence_and_figure_clock() -> None:
    from teachrl.experiments.summary import figure_series, intervention_analysis

    records = _two_records()
    from teachrl.experiments.summary import summarize_condition

    c = summarize_condition(records, window=20, threshold=0.95)
    a = intervention_analysis({"hd-s-rl-fb": c})["by_condition"]["hd-s-rl-fb"]
    assert a["per_repetition_until_convergence"] == pytest.approx((16 * 40 + 16 * 50) / 2)
    assert a["per_repetition_whole_run"] == pytest.approx(16 * 50)
    snaps = figure_series({"hd-s-rl-fb": records})["hd-s-rl-fb"]["snapshots"]
    assert snaps["robot_time"][0] == pytest.approx(20.0)  # the demonstrations, on the clock
    assert snaps["robot_time"][4] == pytest.approx(20.0 + 160.0)


def test_the_speed_up_s_other_ratios_and_an_rl_lower_bound() -> None:
    rl = {**_condition(1500.0, 1500.0, True), "motion_robot_time_s": 1200.0}
    fb = {**_condition(150.0, 250.0), "motion_robot_time_s": 100.0, "episodes_to_converge": 30}
    s = speedup({"rl": rl, "hd-s-rl-fb": fb})
    assert s["without_waiting"] == pytest.approx(12.0)
    assert s["episodes"] == pytest.approx(150.0 / 30)
    assert s["bound"] == "a lower bound: RL did not always converge"


def test_a_ratio_interval_leaves_its_share_of_resamples_on_each_side() -> None:
    import numpy as np

    fb, rl = [5, 60, 15, 65, 20, 45], [35, 40, 50, 30, 45, 30]
    lo, hi = ratio_interval(fb, rl, level=0.9)
    a, b = np.asarray(fb, float), np.asarray(rl, float)
    picks = np.random.default_rng(1).integers(6, size=(20_000, 6))  # another seed's resamples
    ratios = a[picks].mean(axis=1) / b[picks].mean(axis=1)
    assert np.mean(ratios < lo) == pytest.approx(0.05, abs=0.01)
    assert np.mean(ratios > hi) == pytest.approx(0.05, abs=0.01)
