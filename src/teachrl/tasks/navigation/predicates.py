"""Room-exit predicates and r-actions, from the laser (and odometry) alone (section 3.1).

A frame holds the scan (``ranges`` at ``angles`` relative to the heading), the ``odometry`` and,
for reward, success and the expert only, the ground truth (``pose``, ``room``, ``status``). The
r-state reads, for instance::

    doors_detected(right, close) ∧ place(in-room)

- ``doors_detected(Dir, Dist)``: the paper's door (a right discontinuity followed by a left one,
  at the mean of their angles and ranges; :func:`~teachrl.tasks.navigation.laser.detect_doors`),
  the nearest one when several are seen, so a room with three doors reads like a room with one.
  ``Dir`` is ``front`` when driving straight on passes between its jambs with the robot's width
  to spare (a door far away is "in front" only when aimed at closely, a near one more loosely,
  which is what decides whether ``forward`` goes through), else ``left`` or ``right`` by the
  sign of its angle, ``back`` beyond 120°. ``Dist`` is ``close`` within 1.5 m (the jambs are
  near enough to touch: line up before going), ``far`` within 4 m, ``veryfar`` beyond (few
  beams cross the gap there, the estimate is rough);
- ``place(in-room | in-doorway | outside)``: from the share of beams that meet nothing and
  whether two jambs stand on opposite sides (:func:`~teachrl.tasks.navigation.laser.place`);
- ``obstacle(Dir, close)``: something within reach ahead in the robot's path (front), or at
  its side (left, right): what it needs to avoid walls and furniture.

R-actions: ``forward``, ``turn(left)``, ``turn(right)``. Their magnitudes are qualitative, as
pick-and-place's moves are: ``forward`` drives fast with the way ahead clear and slowly
otherwise; a turn is ``slight`` towards a door within 35° of the heading and ``sharp`` otherwise;
:func:`instantiate` draws (v, w) in the range of that magnitude.
"""

from __future__ import annotations

import numpy as np

from teachrl.core.predicates import Frame, PredicateSet, predicate
from teachrl.core.relational import Atom, RAction, RState
from teachrl.tasks.navigation.envs import ANGLES, RANGE_MAX, V_MAX, W_MAX
from teachrl.tasks.navigation.laser import DetectedDoor, detect_doors, place
from teachrl.tasks.navigation.rooms import ROBOT_RADIUS

CLOSE, FAR = 1.5, 4.0
"""Upper bounds (m) of a door's ``close`` and ``far``."""
BACK = np.radians(120)
"""A door farther round than this from the heading is ``back``."""
PASS_MARGIN = 0.05
"""Room (m) to spare beside the robot between a door's jambs for the door to be ``front``."""
AHEAD = 0.5
"""Reach (m) ahead within which something in the robot's path is ``obstacle(front, close)``."""
BESIDE = 0.3
"""Reach (m) within which something at the robot's side is ``obstacle(left|right, close)``."""
SLIGHT = np.radians(35)
"""A turn towards a door within this angle of the heading is slight."""
CLEAR = 1.5
"""Free path (m) ahead above which ``forward`` drives fast."""
SPEEDS = {"fast": (0.6, 0.8), "slow": (0.25, 0.4)}
"""Ranges (m/s) of ``forward``'s linear speed by magnitude."""
TURNS = {"slight": (0.3, 0.6), "sharp": (1.0, 1.5)}
"""Ranges (rad/s) of a turn's rate by magnitude (on the spot: a disc turning touches nothing)."""

FORWARD = RAction(Atom("forward"))
TURN_LEFT = RAction(Atom("turn", ("left",)))
TURN_RIGHT = RAction(Atom("turn", ("right",)))
ACTIONS = (FORWARD, TURN_LEFT, TURN_RIGHT)


def scan(frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    """The frame's ranges and their angles."""
    return np.asarray(frame["ranges"], dtype=float), np.asarray(frame.get("angles", ANGLES))


def doors(frame: Frame) -> list[DetectedDoor]:
    """The doors in the frame's scan (cached in the frame: several predicates read them)."""
    cached = frame.get("_doors") if isinstance(frame, dict) else None
    if cached is None:
        cached = detect_doors(*scan(frame))
        if isinstance(frame, dict):
            frame["_doors"] = cached
    return list(cached)


def nearest_door(frame: Frame) -> DetectedDoor | None:
    """The nearest door seen, if any."""
    found = doors(frame)
    return min(found, key=lambda d: d.distance) if found else None


def passes(door: DetectedDoor, margin: float = PASS_MARGIN) -> bool:
    """Whether driving straight on passes between the door's jambs with ``margin`` to spare."""
    (xr, yr), (xl, yl) = door.right, door.left
    if xr <= 0 and xl <= 0:
        return False
    need = ROBOT_RADIUS + margin
    return yr < -need and yl > need


def door_direction(door: DetectedDoor) -> str:
    """front, left, right or back (see the module docstring)."""
    if abs(door.angle) > BACK:
        return "back"
    if passes(door):
        return "front"
    return "left" if door.angle > 0 else "right"


def door_distance(door: DetectedDoor) -> str:
    """close, far or veryfar."""
    return "close" if door.distance < CLOSE else "far" if door.distance < FAR else "veryfar"


@predicate("doors_detected", "Dir", "Dist")
def doors_detected(frame: Frame) -> list[tuple[str, str]]:
    """The nearest door seen: its qualitative direction and distance."""
    door = nearest_door(frame)
    return [] if door is None else [(door_direction(door), door_distance(door))]


@predicate("place", "Where")
def place_of(frame: Frame) -> list[tuple[str]]:
    """Where the robot is: in-room, in-doorway or outside."""
    return [(place(*scan(frame), RANGE_MAX),)]


def path_distance(frame: Frame, width: float = ROBOT_RADIUS + 0.06) -> float:
    """How far (m) the robot can drive straight on before touching something."""
    r, a = scan(frame)
    x, y = r * np.cos(a), r * np.sin(a)
    in_path = (x > 0) & (np.abs(y) < width)
    return float(x[in_path].min()) if in_path.any() else RANGE_MAX


@predicate("obstacle", "Dir", "Dist")
def obstacle(frame: Frame) -> list[tuple[str, str]]:
    """Something within reach: ahead in the robot's path, or at its left or right."""
    r, a = scan(frame)
    found = []
    if path_distance(frame) < AHEAD:
        found.append(("front", "close"))
    side = (np.abs(a) > np.radians(30)) & (np.abs(a) < np.radians(150)) & (r < BESIDE)
    if np.any(side & (a > 0)):
        found.append(("left", "close"))
    if np.any(side & (a < 0)):
        found.append(("right", "close"))
    return found


PREDICATES = PredicateSet([doors_detected, place_of, obstacle])


def turn_magnitude(frame: Frame) -> str:
    """slight towards a door near the heading, else sharp."""
    door = nearest_door(frame)
    return "slight" if door is not None and abs(door.angle) < SLIGHT else "sharp"


def speed_magnitude(frame: Frame) -> str:
    """fast with the way ahead clear, else slow."""
    return "fast" if path_distance(frame) > CLEAR else "slow"


def instantiate(atom: Atom, frame: Frame, rng: np.random.Generator) -> np.ndarray:
    """A primitive (v, w) command in [-1, 1]^2 for an r-action, drawn in its magnitude's range."""
    if atom == FORWARD.atom:
        low, high = SPEEDS[speed_magnitude(frame)]
        return np.array([rng.uniform(low, high) / V_MAX, rng.uniform(-0.05, 0.05)])
    if atom.name == "turn" and atom.args in (("left",), ("right",)):
        low, high = TURNS[turn_magnitude(frame)]
        sign = 1.0 if atom.args[0] == "left" else -1.0
        return np.array([0.0, sign * rng.uniform(low, high) / W_MAX])
    raise ValueError(f"room exit has no r-action {atom}")


def abstract_action(frame: Frame, command: np.ndarray) -> Atom | None:
    """The r-action of a (v, w) command: a turn when it turns more than it drives (1 m of
    travel counts as 1 rad), forward when it drives on, None when it stands still."""
    v, w = float(command[0]) * V_MAX, float(command[1]) * W_MAX
    if abs(v) < 0.02 and abs(w) < 0.05:
        return None
    if abs(w) > abs(v):
        return TURN_LEFT.atom if w > 0 else TURN_RIGHT.atom
    return FORWARD.atom if v > 0 else None


def applicable(atom: Atom, state: RState) -> bool:
    """Every r-action applies, except ``forward`` into something right ahead.

    >>> applicable(FORWARD.atom, RState.of([Atom("obstacle", ("front", "close"))]))
    False
    """
    if atom == FORWARD.atom:
        return Atom("obstacle", ("front", "close")) not in state
    return True


def preconditions(atom: Atom, state: RState) -> RState:
    """An r-action depends on the whole r-state (it is small)."""
    return state


def task_reward(frame: Frame, next_frame: Frame) -> tuple[float, bool]:
    """R_task: +100 out of the room (ends), -100 on a collision (ends), -1 a step."""
    collided, outside = (bool(v) for v in np.asarray(next_frame["status"])[:2])
    if outside:
        return 100.0, True
    if collided:
        return -100.0, True
    return -1.0, False


def blend_group(action: RAction) -> str | None:
    """Driving and turning blend into an arc; the two turns are one group."""
    if action.atom == FORWARD.atom:
        return "drive"
    if action.name == "turn":
        return "turn"
    return None
