"""Pick-and-place predicates and r-actions: the paper's state (H, W, D, dH, dW, dD) (section 4).

A frame holds the gripper, object and goal positions (metres, x forward, y left, z up, the Fetch
robot's frame) and the finger opening. The state is relative to the current *target*: the object
until it is held, then the goal. With the gripper facts that the task needs, an r-state reads::

    dist(d, far) ∧ dist(h, veryfar) ∧ dist(w, over) ∧ gripper(open) ∧ side(d, back) ∧ side(h, up)

``side(Axis, Dir)`` is the paper's H, W, D (which side of the target the gripper is on) and
``dist(Axis, Qual)`` its dH, dW, dD. The r-actions are ``move(Dir)`` for the six directions,
whose primitive magnitude depends on the qualitative distance along that axis, plus ``grasp``
and ``release``.
"""

from __future__ import annotations

import numpy as np

from teachrl.core.predicates import Frame, PredicateSet, predicate
from teachrl.core.relational import Atom, RAction, RState

AXES = ("d", "w", "h")
"""Depth (x, front/back), width (y, left/right), height (z, up/down): frame axes 0, 1, 2."""
DIRECTIONS = {  # direction -> (axis index, sign)
    "front": (0, 1.0),
    "back": (0, -1.0),
    "left": (1, 1.0),
    "right": (1, -1.0),
    "up": (2, 1.0),
    "down": (2, -1.0),
}
AXIS_OF = {d: AXES[i] for d, (i, _) in DIRECTIONS.items()}
QUALS = ("over", "veryclose", "close", "far", "veryfar")
THRESHOLDS = (0.01, 0.025, 0.05, 0.10)
"""Upper bounds (m) of |gripper - target| along an axis for over, veryclose, close and far."""
MAGNITUDES = {
    "over": (0.003, 0.006),
    "veryclose": (0.008, 0.016),
    "close": (0.018, 0.030),
    "far": (0.035, 0.050),
    "veryfar": (0.045, 0.050),
}
"""Range (m) of a move's displacement by the qualitative distance along its axis: a move is long
when the target is far and short when it is close (the paper's pD). At most 0.05 m: one Fetch
step."""
ACTION_SCALE = 0.05
"""A primitive action is (dx, dy, dz, grip) in [-1, 1]; the displacement is ACTION_SCALE times
(dx, dy, dz)."""
FINGERS_OPEN = 0.07
"""Finger opening (m) above which the gripper counts as open."""
GRASP_TOLERANCE = 0.02
"""Per-axis distance (m) between gripper and object within which a closing gripper holds it."""
SUCCESS_DISTANCE = 0.05
"""The object is delivered when it is within this distance (m) of the goal (as in Fetch)."""
WORKSPACE_LOW = np.array([1.05, 0.40, 0.415])
WORKSPACE_HIGH = np.array([1.65, 1.10, 0.90])
"""The table's work volume (m, Fetch's world frame); the gripper never leaves it."""

MOVES = tuple(RAction(Atom("move", (d,))) for d in DIRECTIONS)
GRASP = RAction(Atom("grasp"))
RELEASE = RAction(Atom("release"))
ACTIONS = (*MOVES, GRASP, RELEASE)


def quality(distance: float) -> str:
    """The qualitative distance of an absolute distance along one axis.

    >>> quality(0.004), quality(0.03), quality(0.3)
    ('over', 'close', 'veryfar')
    """
    for qual, bound in zip(QUALS, THRESHOLDS, strict=False):
        if distance < bound:
            return qual
    return QUALS[-1]


def gripper_open(frame: Frame) -> bool:
    """True when the fingers are open."""
    return bool(frame["fingers"] > FINGERS_OPEN)


def is_holding(frame: Frame) -> bool:
    """True when the gripper is closed on the object (from geometry alone, for any source)."""
    fingers = float(frame["fingers"])
    if fingers > FINGERS_OPEN or fingers < 0.02:
        return False
    delta = np.abs(np.asarray(frame["object"]) - np.asarray(frame["gripper"]))
    return bool(np.all(delta < 0.03))


def target(frame: Frame) -> np.ndarray:
    """The current target: the object until it is held, then the goal."""
    return np.asarray(frame["goal"] if is_holding(frame) else frame["object"])


def offsets(frame: Frame) -> np.ndarray:
    """gripper - target along (d, w, h)."""
    return np.asarray(frame["gripper"]) - target(frame)


@predicate("side", "Axis", "Dir")
def side(frame: Frame) -> list[tuple[str, str]]:
    """Which side of the target the gripper is on, per axis not already over it (H, W, D)."""
    delta = offsets(frame)
    names = (("front", "back"), ("left", "right"), ("up", "down"))
    return [
        (AXES[i], names[i][0] if delta[i] > 0 else names[i][1])
        for i in range(3)
        if abs(delta[i]) >= THRESHOLDS[0]
    ]


@predicate("dist", "Axis", "Qual")
def dist(frame: Frame) -> list[tuple[str, str]]:
    """The qualitative distance to the target along each axis (dH, dW, dD)."""
    delta = offsets(frame)
    return [(AXES[i], quality(abs(float(delta[i])))) for i in range(3)]


@predicate("gripper", "State")
def gripper(frame: Frame) -> list[tuple[str]]:
    """Whether the gripper is open or closed."""
    return [("open",)] if gripper_open(frame) else [("closed",)]


@predicate("holding")
def holding(frame: Frame) -> bool:
    """The gripper holds the object."""
    return is_holding(frame)


PREDICATES = PredicateSet([side, dist, gripper, holding])


def abstract_action(frame: Frame, command: np.ndarray) -> Atom | None:
    """The r-action a primitive command stands for: a gripper change, else its dominant motion.

    Returns None for a command that neither moves (under 1 mm) nor changes the gripper.
    """
    command = np.asarray(command, dtype=float)
    is_open = gripper_open(frame)
    if command[3] < 0 and is_open:
        return GRASP.atom
    if command[3] > 0 and not is_open:
        return RELEASE.atom
    motion = command[:3] * ACTION_SCALE
    axis = int(np.argmax(np.abs(motion)))
    if abs(motion[axis]) < 1e-3:
        return None
    for name, (i, sign) in DIRECTIONS.items():
        if i == axis and sign * motion[axis] > 0:
            return Atom("move", (name,))
    return None  # pragma: no cover - every axis/sign pair is a direction


def instantiate(atom: Atom, frame: Frame, rng: np.random.Generator) -> np.ndarray:
    """A primitive command for an r-action, chosen at random among those it stands for.

    A move's displacement is drawn uniformly from the magnitude range of the qualitative distance
    along its axis; the gripper command keeps the gripper as it is.
    """
    command = np.zeros(4)
    keep = 1.0 if gripper_open(frame) else -1.0
    if atom.name == "grasp":
        command[3] = -1.0
        return command
    if atom.name == "release":
        command[3] = 1.0
        return command
    if atom.name != "move" or len(atom.args) != 1 or atom.args[0] not in DIRECTIONS:
        raise ValueError(f"pick-and-place has no r-action {atom}")
    axis, sign = DIRECTIONS[atom.args[0]]
    qual = quality(abs(float(offsets(frame)[axis])))
    low, high = MAGNITUDES[qual]
    command[axis] = sign * rng.uniform(low, high) / ACTION_SCALE
    command[3] = keep
    return command


def applicable(atom: Atom, state: RState) -> bool:
    """Whether an r-action can apply in an r-state: the "state predicates that make it applicable".

    A move needs its axis not yet over the target (a ``side`` atom on that axis; either
    direction, the learner finds which), or, for ``move(up)``, an empty hand beside the object
    at its height (:func:`beside_object`); a grasp an open, empty gripper over the object on all
    three axes (the object between the fingers); a release a closed, empty gripper (re-opening
    after a missed grasp). Releasing the held object is never a step towards the goal here
    (delivery is the object at the goal, held or not), and as a way out worth -10 it would cap
    the value of every state the learner is still unsure of at -10: the robot would learn to
    drop things rather than to carry them.

    >>> s = RState.of([Atom("side", ("w", "left")), Atom("gripper", ("open",))])
    >>> applicable(Atom("move", ("right",)), s), applicable(Atom("move", ("up",)), s)
    (True, False)
    """
    if atom.name == "move" and atom.args and atom.args[0] in AXIS_OF:
        axis = AXIS_OF[atom.args[0]]
        if any(a.name == "side" and a.args[0] == axis for a in state):
            return True
        return atom.args[0] == "up" and beside_object(state)
    if atom.name == "grasp":
        return Atom("gripper", ("open",)) in state and all(
            Atom("dist", (axis, "over")) in state for axis in AXES
        )
    if atom.name == "release":
        return Atom("gripper", ("closed",)) in state and Atom("holding") not in state
    return False


def beside_object(state: RState) -> bool:
    """An empty hand at the object's height but not over it: it must lift to pass the object
    (a sideways move pushes it), so ``move(up)`` applies here although the height is "over".

    >>> beside_object(RState.of([Atom("dist", ("h", "over")), Atom("side", ("w", "left"))]))
    True
    """
    return (
        Atom("dist", ("h", "over")) in state
        and Atom("holding") not in state
        and any(a.name == "side" and a.args[0] in ("d", "w") for a in state)
    )


def blend_group(action: RAction) -> str | None:
    """Moves blend across axes; gripper actions never blend."""
    if action.name == "move" and action.args and action.args[0] in AXIS_OF:
        return AXIS_OF[action.args[0]]
    return None


def preconditions(atom: Atom, state: RState) -> RState:
    """The atoms an r-action depends on: for a move, its axis and the gripper; else the gripper
    and every distance (a grasp needs the gripper over the object on all three axes).

    >>> s = RState.of([Atom("dist", ("w", "far")), Atom("side", ("w", "left")),
    ...                Atom("dist", ("h", "over")), Atom("holding")])
    >>> str(preconditions(Atom("move", ("right",)), s))
    'dist(w, far) ∧ holding ∧ side(w, left)'
    """
    if atom.name == "move" and atom.args and atom.args[0] in AXIS_OF:
        axis = AXIS_OF[atom.args[0]]
        keep = [
            a for a in state if a.name in ("gripper", "holding") or (a.args and a.args[0] == axis)
        ]
    else:
        keep = [a for a in state if a.name in ("gripper", "holding", "dist")]
    return RState.of(keep)


def delivered(frame: Frame) -> bool:
    """The object is at the goal."""
    delta = np.asarray(frame["object"]) - np.asarray(frame["goal"])
    return bool(np.linalg.norm(delta) < SUCCESS_DISTANCE)


def out_of_workspace(position: np.ndarray) -> bool:
    """True when a gripper position lies outside the work volume."""
    p = np.asarray(position)
    return bool(np.any(p < WORKSPACE_LOW - 1e-9) or np.any(p > WORKSPACE_HIGH + 1e-9))


def dropped(frame: Frame, next_frame: Frame) -> bool:
    """The object left the gripper away from the goal (released or slipped)."""
    return is_holding(frame) and not is_holding(next_frame) and not delivered(next_frame)


def fell(frame: Frame) -> bool:
    """The object is below the table: pushed off it, it can never be delivered."""
    return bool(np.asarray(frame["object"])[2] < WORKSPACE_LOW[2] - 0.05)


def task_reward(frame: Frame, next_frame: Frame) -> tuple[float, bool]:
    """The paper's R_task and whether the episode ends.

    +100 at the goal (ends), -10 outside the working area, -1 otherwise. Dropping the object
    away from the goal, or pushing it off the table, also costs -10 and ends the episode (the
    paper's "falls from the gripper during its transfer"): without it, releasing and
    re-grasping looks like a gamble worth taking, since while the gripper is empty the r-state
    says nothing of the goal; and ending for free, pushing the block off is a cheap way out.
    """
    if delivered(next_frame):
        return 100.0, True
    if dropped(frame, next_frame) or fell(next_frame):
        return -10.0, True
    if out_of_workspace(next_frame["gripper"]):
        return -10.0, False
    return -1.0, False
