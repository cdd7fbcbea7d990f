"""Convergence arithmetic on hand-made series: the definition the report states, to the episode."""

from __future__ import annotations

import pytest

from teachrl.experiments.report import convergence, convergence_episode, moving_success


def test_moving_success_uses_what_there_is_at_the_start():
    assert moving_success([True, False, True, True, True], 3) == pytest.approx(
        [1.0, 0.5, 2 / 3, 2 / 3, 1.0]
    )


def test_success_from_the_first_episode_converges_at_once():
    assert convergence_episode([True] * 30, 20, 0.95) == 1


def test_one_failure_in_a_full_window_is_allowed_at_95_percent():
    # A failure at episode 3: partial windows before episode 20 hold it at < 95% (18/19), the
    # full window at episode 20 is 19/20 = 95%, so convergence is episode 20.
    series = [True, True, False] + [True] * 40
    assert convergence_episode(series, 20, 0.95) == 20


def test_two_failures_in_a_window_delay_convergence_until_one_leaves_it():
    # Failures at episodes 10 and 25: the window holds both until episode 29 (10 leaves at 30).
    series = [i not in (10, 25) for i in range(1, 61)]
    assert convergence_episode(series, 20, 0.95) == 30


def test_a_late_failure_resets_convergence():
    series = [True] * 50 + [False, False] + [True] * 30
    # Episodes 51, 52 fail; the window holds both until episode 70; at 71 only 52 is in it.
    assert convergence_episode(series, 20, 0.95) == 71


def test_a_run_that_ends_below_the_threshold_never_converged():
    assert convergence_episode([True] * 30 + [False, False], 20, 0.95) is None
    assert convergence_episode([], 20, 0.95) is None


def test_robot_time_counts_episodes_up_to_convergence_and_unconverged_runs_count_whole():
    episodes = [
        {"success": s, "robot_time": t, "interventions": {"command": 1}}
        for s, t in [(False, 5.0), (True, 3.0), (True, 2.0), (True, 1.0)]
    ]
    record = {
        "episodes": episodes,
        "simulation_time": 8.0,
        "simulation_wall": 4.0,
        "demo_time": 10.0,
    }
    c = convergence(record, window=2, threshold=0.95)
    # Rates: 0, .5, 1, 1 -> converged at episode 3; robot time 5 + 3 + 2; practice 8 * 3/4
    # simulated seconds, 4 * 3/4 wall seconds; Table 2's total: demos + practice wall + robot.
    assert (c["converged"], c["episode"]) == (True, 3)
    assert c["robot_time"] == pytest.approx(10.0)
    assert c["simulation_time"] == pytest.approx(6.0)
    assert c["simulation_wall"] == pytest.approx(3.0)
    assert c["total_time"] == pytest.approx(23.0)
    assert c["interventions"]["command"] == 3
    record["episodes"] = [*episodes, {**episodes[0]}]  # ends with a failure
    c = convergence(record, window=2, threshold=0.95)
    assert (c["converged"], c["episode"]) == (False, 5)
    assert c["robot_time"] == pytest.approx(16.0)
