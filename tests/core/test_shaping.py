"""Delayed credit of qualifiers and undo, at the level of the core."""

import pytest

from teachrl.core.qtable import QTable
from teachrl.core.relational import Atom, RAction, RState
from teachrl.core.shaping import Shaper, ShapingConfig, credit_weights, scaled_reward

S = [RState.of([Atom(f"s{i}")]) for i in range(6)]
GO = RAction.parse("go")


def test_credit_goes_to_steps_inside_the_window_with_weights_summing_to_one() -> None:
    config = ShapingConfig(min_delay=0.2, max_delay=4.0, peak=0.8)
    times = [0.0, 1.0, 2.0, 2.9, 4.4]
    weights = dict(credit_weights(4.5, times, config))
    assert set(weights) == {1, 2, 3}  # 4.4 is too recent (0.1 s), 0.0 too old (4.5 s)
    assert sum(weights.values()) == pytest.approx(1.0)
    # the kernel peaks near 0.8 s: the step 1.6 s earlier outweighs the one 3.5 s earlier
    assert weights[3] > weights[2] > weights[1]


def test_feedback_outside_every_window_goes_to_the_last_judged_step() -> None:
    config = ShapingConfig()
    assert credit_weights(100.0, [0.0, 1.0], config) == [(1, 1.0)]
    assert credit_weights(0.05, [0.0], config) == [(0, 1.0)]
    assert credit_weights(1.0, [], config) == []


def test_apply_then_undo_restores_the_table_exactly() -> None:
    table = QTable()
    shaper = Shaper(ShapingConfig(), alpha=0.5)
    for i, t in enumerate([0.0, 0.5, 1.0, 1.5]):
        table.set(S[i], GO, float(i))
        shaper.record_step(t, S[i], GO)
    before = table.to_dict()
    credit = shaper.apply(table, event_time=2.0, reward=-50.0)
    total = sum(table.q(S[i], GO) - i for i in range(4))
    assert total == pytest.approx(0.5 * -50.0)
    assert credit.reward == -50.0
    shaper.undo(table)
    after = table.to_dict()
    for b, a in zip(before["states"], after["states"], strict=True):
        assert b["actions"][0]["q"] == pytest.approx(a["actions"][0]["q"])
    assert shaper.undo(table) is None


def test_intensity_scales_within_bounds() -> None:
    config = ShapingConfig(intensity_bounds=(0.5, 2.0))
    assert scaled_reward(-50.0, 3.0, config) == -100.0
    assert scaled_reward(-50.0, 0.1, config) == -25.0
    with pytest.raises(ValueError):
        ShapingConfig(intensity_bounds=(1.5, 2.0))


def test_undo_takes_back_that_a_command_was_shown() -> None:
    table = QTable()
    shaper = Shaper()
    table.add(S[0], GO, shown=True)
    shaper.command(table, S[0], GO)
    assert table.entry(S[0], GO).shown == 2  # type: ignore[union-attr]
    shaper.undo(table)
    assert table.entry(S[0], GO).shown == 1  # type: ignore[union-attr]


def test_a_long_episode_keeps_every_step_the_window_can_still_credit() -> None:
    shaper, table = Shaper(ShapingConfig()), QTable()
    for i in range(257):  # 0.1 s steps: the 257th prunes the list
        shaper.record_step(i * 0.1, S[i % 6], GO)
    times = shaper.apply(table, 25.6, 10.0).times
    assert min(times) < 22.0  # delays up to max_delay (4 s) are still in the window


def test_loud_feedback_changes_the_table_by_its_scaled_reward() -> None:
    table, shaper = QTable(), Shaper(alpha=0.5)
    shaper.record_step(0.0, S[0], GO)
    credit = shaper.apply(table, 1.0, 10.0, intensity=2.0)
    assert credit.reward == 20.0
    assert table.q(S[0], GO) == pytest.approx(0.5 * 20.0)
    assert [c[3] for c in credit.changes] == [pytest.approx(20.0)]
