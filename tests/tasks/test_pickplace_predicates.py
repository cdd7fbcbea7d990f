"""Pick-and-place predicates, r-actions and their primitive instantiation."""

import numpy as np
import pytest

from teachrl.core.relational import Atom
from teachrl.tasks.pickplace import predicates as P
from teachrl.tasks.pickplace.frame import TABLE_HEIGHT


def frame(
    g: list[float], fingers: float = 0.1, obj: list[float] | None = None
) -> dict[str, object]:
    return {
        "gripper": np.array(g),
        "object": np.array(obj or [1.30, 0.75, TABLE_HEIGHT]),
        "goal": np.array([1.20, 0.90, 0.70]),
        "fingers": fingers,
    }


def test_state_is_relative_to_the_object_then_to_the_goal() -> None:
    f = frame([1.36, 0.75, TABLE_HEIGHT + 0.2])
    assert str(P.PREDICATES.rstate(f)) == (
        "dist(d, far) ∧ dist(h, veryfar) ∧ dist(w, over) ∧ gripper(open) ∧ side(d, front) ∧ "
        "side(h, up)"
    )
    held = frame([1.30, 0.75, TABLE_HEIGHT], fingers=0.05)
    s = P.PREDICATES.rstate(held)
    assert Atom("holding") in s and s.value("side", "h") == "down"  # the goal is above


def test_move_magnitude_depends_on_the_qualitative_distance() -> None:
    rng = np.random.default_rng(0)
    far = frame([1.30, 0.75 + 0.3, TABLE_HEIGHT])
    near = frame([1.30, 0.75 + 0.015, TABLE_HEIGHT])
    big = abs(P.instantiate(Atom("move", ("right",)), far, rng)[1]) * P.ACTION_SCALE
    small = abs(P.instantiate(Atom("move", ("right",)), near, rng)[1]) * P.ACTION_SCALE
    assert 0.045 <= big <= 0.05 and 0.008 <= small <= 0.016
    assert P.instantiate(Atom("grasp"), far, rng)[3] < 0
    with pytest.raises(ValueError):
        P.instantiate(Atom("fly"), far, rng)


def test_abstract_action_inverts_instantiate() -> None:
    rng = np.random.default_rng(1)
    f = frame([1.40, 0.60, 0.60])
    for action in P.ACTIONS:
        atom = action.atom
        if atom.name == "release":
            g = frame([1.40, 0.60, 0.60], fingers=0.0)
            assert P.abstract_action(g, P.instantiate(atom, g, rng)) == atom
        else:
            assert P.abstract_action(f, P.instantiate(atom, f, rng)) == atom
    assert P.abstract_action(f, np.array([0.0, 0.0, 0.0, 1.0])) is None


def test_applicability_and_rewards() -> None:
    over = P.PREDICATES.rstate(frame([1.30, 0.75, TABLE_HEIGHT]))
    assert P.applicable(Atom("grasp"), over)
    assert not P.applicable(Atom("move", ("up",)), over)
    away = P.PREDICATES.rstate(frame([1.36, 0.75, TABLE_HEIGHT]))
    assert not P.applicable(Atom("grasp"), away)
    assert P.applicable(Atom("move", ("back",)), away)
    assert P.applicable(Atom("move", ("front",)), away)  # either direction: learning finds which
    held, dropped = frame([1.30, 0.75, 0.6], 0.05, [1.30, 0.75, 0.6]), frame([1.30, 0.75, 0.6])
    assert P.task_reward(held, dropped) == (-10.0, True)
    outside = frame([2.0, 0.75, 0.6])
    assert P.task_reward(dropped, outside) == (-10.0, False)
    delivered = frame([1.2, 0.9, 0.7], 0.05, [1.2, 0.9, 0.7])
    assert P.task_reward(held, delivered) == (100.0, True)


def test_an_empty_hand_beside_the_block_lifts_before_moving_sideways() -> None:
    from teachrl.tasks.pickplace.expert import expert_action

    beside = frame([1.36, 0.75, TABLE_HEIGHT])  # at the block's height, 6 cm in front of it
    s = P.PREDICATES.rstate(beside)
    assert Atom("dist", ("h", "over")) in s and P.beside_object(s)
    # Moving back would push the block; lifting applies although the height is "over".
    assert P.applicable(Atom("move", ("up",)), s)
    assert not P.applicable(Atom("move", ("down",)), s)
    assert expert_action(beside) == Atom("move", ("up",))
    # 4 cm above the block's centre the fingertips (2 cm below the hand) still meet its top, as
    # on Fetch: lift. Clear of them, the expert closes the gap as before.
    low = frame([1.36, 0.75, TABLE_HEIGHT + 0.04])
    assert expert_action(low) == Atom("move", ("up",))
    high = frame([1.36, 0.75, TABLE_HEIGHT + 0.05])
    assert expert_action(high) == Atom("move", ("back",))
    # Carrying, or over the block, nothing changes.
    assert not P.beside_object(P.PREDICATES.rstate(frame([1.30, 0.75, TABLE_HEIGHT])))
