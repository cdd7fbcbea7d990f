"""Blending discrete actions into one continuous action (section 4 of the paper)."""

import numpy as np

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
