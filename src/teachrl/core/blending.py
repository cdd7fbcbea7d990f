"""Continuous actions from discrete ones (section 4 of the paper).

"During the execution of actions it is possible to produce continuous actions by combining the
discrete actions of the current policy ... a linear combination of the discrete action on each
direction with the larger Q-values ... proportional to the magnitude of the used Q-values and the
updating function over the Q-values is also proportionally performed over all the involved
discrete actions."

Here: in each *group* (for pick-and-place, an axis) the best action is kept; the best ``k`` groups
whose value is not far below the best are blended with weights proportional to how far their Q is
above the worst action of the row, normalized so the best action has weight 1 (it moves as far as
it would alone, the others proportionally less).

>>> from teachrl.core.relational import RAction
>>> up, right, grasp = (RAction.parse(t) for t in ("move(up)", "move(right)", "grasp"))
>>> row = {up: 10.0, right: 6.0, grasp: 0.0}
>>> [(str(a), round(w, 2)) for a, w in blend_weights(row, lambda a: a.args[0] if a.args else None)]
[('move(up)', 1.0), ('move(right)', 0.6)]
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from teachrl.core.relational import RAction


def blend_weights(
    row: Mapping[RAction, float],
    group: Callable[[RAction], str | None],
    k: int = 3,
    margin: float = 0.5,
) -> list[tuple[RAction, float]]:
    """The discrete actions to combine and their weights (best first, best weight 1).

    Args:
        row: Q-values of the actions known in the current r-state.
        group: the direction group of an action (e.g. its axis), or None for an action that
            cannot be blended (grasp, release); such an action, when best, is taken alone.
        k: at most this many groups are blended.
        margin: a group joins only if its Q is at least ``margin`` of the way from the row's
            worst to its best value, so clearly bad directions never leak into the motion.
    """
    if not row:
        return []
    ordered = sorted(row.items(), key=lambda kv: -kv[1])
    best_action, best_q = ordered[0]
    if group(best_action) is None or len(ordered) == 1:
        return [(best_action, 1.0)]
    floor = ordered[-1][1]
    span = best_q - floor
    if span <= 0:
        return [(best_action, 1.0)]
    chosen: list[tuple[RAction, float]] = []
    seen: set[str] = set()
    for action, q in ordered:
        g = group(action)
        if g is None or g in seen:
            continue
        strength = (q - floor) / span
        if strength < margin:
            break
        seen.add(g)
        chosen.append((action, strength))
        if len(chosen) == k:
            break
    return chosen


def combine(primitives: Sequence[np.ndarray], weights: Sequence[float]) -> np.ndarray:
    """The linear combination sum_i w_i * a_i of primitive actions.

    >>> combine([np.array([1.0, 0.0]), np.array([0.0, 2.0])], [1.0, 0.5]).tolist()
    [1.0, 1.0]
    """
    if len(primitives) != len(weights) or not primitives:
        raise ValueError("need as many weights as primitives, at least one")
    total = np.zeros_like(np.asarray(primitives[0], dtype=float))
    for p, w in zip(primitives, weights, strict=True):
        total += w * np.asarray(p, dtype=float)
    return total
