"""Blending discrete actions into one continuous action (section 4 of the paper)."""

import numpy as np
import pytest

from teachrl.core.blending import blend_weights, combine
from teachrl.core.relational import RAction

UP, RIGHT, FRONT, DOWN, GRASP = (
    RAction.parse(t) for t in ("move(up)", "move(right)", "move(front)", "move(down)", "grasp")
)
AXIS = {"up": "h", "down": "h", "right": "w", "front": "d"}


def group(a: RAction) -> str | None:
    return AXIS.get(a.args[0]) if a.args else None


def test_best_of_each_direction_blended_in_proportion_to_q() -> None:
    row = {UP: 10.0, DOWN: 9.0, RIGHT: 8.0, FRONT: 2.0, GRASP: 0.0}
    weights = blend_weights(row, group, k=3, margin=0.5)
    # down is dropped (same axis as up); front is too far below the best to join
    assert [(str(a), round(w, 2)) for a, w in weights] == [("move(up)", 1.0), ("move(right)", 0.8)]
    command = combine([np.array([0, 0, 1.0]), np.array([0, -1.0, 0])], [w for _, w in weights])
    assert np.allclose(command, [0, -0.8, 1.0])


def test_a_gripper_action_is_never_blended() -> None:
    assert blend_weights({GRASP: 5.0, UP: 1.0}, group) == [(GRASP, 1.0)]
    assert blend_weights({}, group) == []


def test_a_row_of_equal_values_is_its_first_action_alone() -> None:
    """No span between best and worst: nothing to weigh, the best is taken alone."""
    assert blend_weights({UP: 5.0, RIGHT: 5.0}, group) == [(UP, 1.0)]


def test_a_group_exactly_at_the_margin_joins_and_k_caps_the_groups() -> None:
    """``margin`` is inclusive; at most ``k`` groups are blended."""
    row = {UP: 10.0, RIGHT: 5.0, GRASP: 0.0}
    assert blend_weights(row, group, margin=0.5) == [(UP, 1.0), (RIGHT, 0.5)]
    row = {UP: 10.0, RIGHT: 9.0, FRONT: 8.0, GRASP: 0.0}
    assert [a for a, _ in blend_weights(row, group, k=2, margin=0.1)] == [UP, RIGHT]


def test_weights_are_measured_from_the_rows_worst_value() -> None:
    """Strength is how far a Q is above the row's worst, not above zero: all-negative rows
    (every step costs) blend too."""
    row = {UP: -2.0, RIGHT: -6.0, GRASP: -10.0}
    assert blend_weights(row, group) == [(UP, 1.0), (RIGHT, 0.5)]


def test_combine_needs_one_weight_per_primitive_and_at_least_one() -> None:
    """Nothing to combine, or a weight missing, is a ValueError, not an IndexError."""
    for primitives, weights in (([], []), ([np.zeros(2)], [1.0, 0.5])):
        with pytest.raises(ValueError, match="as many weights"):
            combine(primitives, weights)
