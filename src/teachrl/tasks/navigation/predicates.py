"""Room-exit predicates and r-actions, from the laser (and odometry) alone (section 3.1).

A frame holds the scan (``ranges`` at ``angles`` relative to the heading), the ``odometry`` and,
for reward, success and the expert only, the ground truth (``pose``, ``room``, ``status``). The
r-state reads, for instance::

    doors_detected(right, close) ∧ place(in-room) ∧ way(right)

- ``doors_detected(Dir, Dist)``: the paper's door (a right discontinuity followed by a left one,
  at the mean of their angles and ranges; :func:`~teachrl.tasks.navigation.laser.detect_doors`),
  the nearest one when several are seen, so a room with three doors reads like a room with one.
  ``Dir`` says where to head to go through it. Standing in front of the door (within its
  funnel), it is ``front`` when driving straight on passes between the jambs with the robot's
  width to spare, else ``left`` or ``right`` by the door's mean angle (the paper's; a door
  straight behind is ``left``, :func:`side`).
  Seen from the side (outside the funnel), no straight drive passes a door: the direction is
  that of the point :data:`APPROACH` in front of it (from the jambs' two points: the laser
  alone), ``front`` within :data:`AIM`. There is no ``back``: behind the robot, either turn
  would do, and a policy free to pick a different one in two neighbouring r-states turns back
  and forth. ``Dist`` is ``close`` within 2 m (the jambs are near: a robot not lined up has to
  turn on the spot rather than on the way), else ``far``. Where something the laser sees
  blocks the straight way to where the door says to head, ``Dir`` is that of the clear heading
  nearest it (:func:`detour`). An exit partly hidden (a piece of furniture is one of the
  discontinuities, so the pair is no door's width apart, but beams escape between them) is a
  door too, at the middle of the escaping beams (:func:`glimpse`): it is still a right
  discontinuity followed by a left one, onto space no beam reaches;
- ``way(Dir)``: which way the robot heads to leave: ``doors_detected``'s direction when a door
  is seen; with none in sight, round the occluding edge that hides most of the room
  (:func:`frontier`: an L's corner, a piece of furniture), else into the most open space
  (:func:`open_space`). In plain rooms it says what ``doors_detected`` says, so the rules
  learned there (``way(left)``: turn left) are the generalization model's to apply where no
  door is in sight;
- ``place(in-room | in-doorway | outside)``: from the share of beams that meet nothing and
  whether two jambs stand on opposite sides (:func:`~teachrl.tasks.navigation.laser.place`);
- ``obstacle(front, close)``: something within reach ahead in the robot's path: what it needs
  to avoid walls and furniture (it turns on the spot, so nothing beside it matters);
- ``askew``: where the robot heads lies more than 35° off its heading (a turn there is
  ``sharp``). ``way(right)`` alone covers both "a little to the right", where driving on gets
  there too, and "off to the side", where it does not.

R-actions: ``forward``, ``turn(left)``, ``turn(right)``. Their magnitudes are qualitative, as
pick-and-place's moves are: ``forward`` drives fast with the way ahead clear and slowly
otherwise; a turn is ``slight`` when where the way says to head lies within 35° of the heading
and ``sharp`` otherwise;
:func:`instantiate` draws (v, w) in the range of that magnitude.
"""

from __future__ import annotations

import numpy as np

from teachrl.core.predicates import Frame, PredicateSet, predicate
from teachrl.core.relational import Atom, RAction, RState
from teachrl.tasks.navigation.envs import ANGLES, RANGE_MAX, V_MAX, W_MAX
from teachrl.tasks.navigation.laser import DetectedDoor, detect_doors, discontinuities, place
from teachrl.tasks.navigation.rooms import ROBOT_RADIUS

CLOSE = 2.0
"""Upper bound (m) of a door's ``close``; beyond it is ``far``."""
FUNNEL_SLOPE = 0.4
"""The funnel in front of a door: between its jambs (less the robot's half-width), widening by
this much per metre in front of the door."""
APPROACH = 0.9
"""Outside the funnel the robot heads for the point this far (m) in front of the door."""
AIM = np.radians(10)
"""Heading error within which the approach point is ``front``."""
BEHIND = np.radians(150)
"""Bearings beyond this on the right count as ``left`` (see :func:`side`)."""
PASS_MARGIN = 0.05
"""Room (m) to spare beside the robot between a door's jambs for the door to be ``front``."""
AHEAD = 0.5
"""Reach (m) ahead within which something in the robot's path is ``obstacle(front, close)``."""
SLIGHT = np.radians(35)
"""A turn towards where the door says to head, within this angle of the heading, is slight."""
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
    """The door to head for: the nearest of those that open onto space the laser does not
    reach (exits), if any. From a doorway, the room behind looks like a door too (between the
    same jambs), but its far wall is in range: it is no way out."""
    exits = [d for d in doors(frame) if d.is_exit(RANGE_MAX)]
    return min(exits, key=lambda d: d.distance) if exits else None


def side(angle: float) -> str:
    """``left`` or ``right`` of a bearing: right only from 0 round to -150°, so that a door
    straight behind is always ``left`` (the robot turning towards it keeps turning one way
    instead of flipping as the door's bearing crosses 180°)."""
    return "right" if -BEHIND < angle < 0 else "left"


def passes(door: DetectedDoor, margin: float = PASS_MARGIN) -> bool:
    """Whether driving straight on passes between the door's jambs with ``margin`` to spare."""
    (xr, yr), (xl, yl) = door.right, door.left
    if xr <= 0 and xl <= 0:  # past the jambs: straight on is out if it points into the gap
        start = np.arctan2(yr, xr)
        return bool((-start) % (2 * np.pi) < (np.arctan2(yl, xl) - start) % (2 * np.pi))
    need = ROBOT_RADIUS + margin
    return yr < -need and yl > need


def in_funnel(door: DetectedDoor) -> bool:
    """Whether the robot stands in front of the door, within the funnel from which a straight
    drive can pass it (the door's jambs, seen from here, are a wide enough gap)."""
    c, n = door_frame(door)
    depth = float(-c @ n)
    lateral = float(np.linalg.norm(-c - depth * n))
    room = door.width / 2 - ROBOT_RADIUS - PASS_MARGIN  # beside the axis, still between jambs
    return lateral <= max(room, 0.0) + FUNNEL_SLOPE * depth


def door_frame(door: DetectedDoor) -> tuple[np.ndarray, np.ndarray]:
    """The door's centre (between its jambs) and its unit normal towards the robot."""
    right, left = np.asarray(door.right), np.asarray(door.left)
    centre = (right + left) / 2
    e = left - right
    n = np.array([-e[1], e[0]]) / max(float(np.linalg.norm(e)), 1e-9)
    return centre, (n if float(centre @ n) < 0 else -n)


def door_target(door: DetectedDoor) -> np.ndarray:
    """Where the robot heads for (its frame): the door's mean point from inside its funnel,
    else the point :data:`APPROACH` in front of the door, from which it can line up."""
    if in_funnel(door):
        return door.point
    centre, n = door_frame(door)
    return np.asarray(centre + APPROACH * n)


def door_direction(door: DetectedDoor, frame: Frame | None = None) -> str:
    """front, left or right (see the module docstring); with the frame's scan, round what
    blocks the straight way to the door (:func:`detour`)."""
    target = door_target(door)
    if frame is not None:
        turned = detour(frame, target)
        if turned is not None:
            return direction_of(turned, frame)
    if in_funnel(door):
        if not passes(door):
            return side(door.angle)
        return direction_of(0.0, frame, door.angle)
    return direction_of(float(np.arctan2(target[1], target[0])), frame)


def direction_of(angle: float, frame: Frame | None = None, aside: float | None = None) -> str:
    """front within :data:`AIM` of the heading, else the side (:func:`side`). Never front with
    something right ahead (``obstacle(front, close)``): then the side of ``aside`` (default
    ``angle``), so that the way never points where ``forward`` cannot go."""
    if abs(angle) >= AIM:
        return side(angle)
    if frame is not None and path_distance(frame) < AHEAD:
        return side(angle if aside is None else aside)
    return "front"


def door_distance(door: DetectedDoor) -> str:
    """close or far."""
    return "close" if door.distance < CLOSE else "far"


@predicate("doors_detected", "Dir", "Dist")
def doors_detected(frame: Frame) -> list[tuple[str, str]]:
    """The nearest door seen: its qualitative direction and distance."""
    door = nearest_door(frame)
    if door is not None:
        return [(door_direction(door, frame), door_distance(door))]
    seen = glimpse(frame)
    if seen is None:
        return []
    return [(head_direction(frame, seen), "close" if np.hypot(*seen) < CLOSE else "far")]


@predicate("place", "Where")
def place_of(frame: Frame) -> list[tuple[str]]:
    """Where the robot is: in-room, in-doorway or outside."""
    return [(place(*scan(frame), RANGE_MAX),)]


PATH_WIDTH = ROBOT_RADIUS + 0.03
"""Half-width (m) of the robot's path ahead: narrower than a door's passing room
(:data:`PASS_MARGIN`), so a door in front never blocks its own way."""


def path_distance(frame: Frame, width: float = PATH_WIDTH) -> float:
    """How far (m) the robot can drive straight on before touching something."""
    r, a = scan(frame)
    x, y = r * np.cos(a), r * np.sin(a)
    in_path = (x > 0) & (np.abs(y) < width)
    return float(x[in_path].min()) if in_path.any() else RANGE_MAX


LOOK = 2.0
"""How far (m) a heading must be clear, at most, for the robot to take it round what blocks the
straight way to where it heads (:func:`detour`)."""
_HEADINGS = ANGLES[:-1]
"""Candidate headings (the beams' directions, the repeated last one left out)."""


def clear_reach(frame: Frame, width: float = PATH_WIDTH) -> np.ndarray:
    """For each of :data:`_HEADINGS`, how far (m) the robot could drive that way before touching
    something the laser sees (cached in the frame)."""
    cached = frame.get("_reach") if isinstance(frame, dict) else None
    if cached is not None:
        return np.asarray(cached)
    r, a = scan(frame)
    x, y = r * np.cos(a), r * np.sin(a)
    c, s = np.cos(_HEADINGS)[:, None], np.sin(_HEADINGS)[:, None]
    along, across = x * c + y * s, np.abs(-x * s + y * c)
    blocking = (along > 0) & (across < width)
    reach = np.where(blocking, along, RANGE_MAX).min(axis=1)
    if isinstance(frame, dict):
        frame["_reach"] = reach
    return np.asarray(reach)


def detour(frame: Frame, target: np.ndarray) -> float | None:
    """The heading (rad) to take towards ``target`` (robot frame) when something the laser sees
    blocks the straight way to it: the clear heading nearest the target's bearing, clear for
    :data:`LOOK` or as far as the target. None when the straight way is clear (or none is)."""
    distance = float(np.hypot(target[0], target[1]))
    bearing = float(np.arctan2(target[1], target[0]))
    need = min(distance, LOOK)
    reach = clear_reach(frame)
    k = int(np.argmin(np.abs(wrap(_HEADINGS - bearing))))
    if reach[k] >= need:
        return None
    ok = np.flatnonzero(reach >= need)
    if not len(ok):
        return None
    best = ok[int(np.argmin(np.abs(wrap(_HEADINGS[ok] - bearing))))]
    return float(_HEADINGS[best])


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return np.asarray((angle + np.pi) % (2 * np.pi) - np.pi)


GLIMPSE_BEAMS = 1
"""Least run of beams that meet nothing for a glimpse of an exit (:func:`glimpse`)."""
EDGE_OFF_LINE = 0.3
"""How far (m) off the line of the near readings the far reading of a discontinuity must lie
for the near one to be an occluding edge rather than a wall seen at a grazing angle."""
FRONTIER_SIDE = 0.5
"""How far (m) beside an occluding edge the robot heads to see behind it (:func:`frontier`)."""


def glimpse(frame: Frame) -> np.ndarray | None:
    """A glimpse of a way out that is no whole door: beams that meet nothing (in a closed room
    only an exit lets a beam out) between occluders that are no door's jambs (a piece of
    furniture hides part of the door). The point (robot frame) at the middle of the widest such
    run, as near as its nearer occluder; None when every beam meets something."""
    r, a = scan(frame)
    r, a = r[:-1], a[:-1]  # the last beam repeats the first
    is_open = r >= RANGE_MAX - 1e-3
    if not is_open.any() or is_open.all():
        return None
    start = int(np.argmin(is_open))
    best: tuple[int, int] | None = None
    run_start, n = -1, len(r)
    for step in range(n + 1):
        k = (start + step) % n
        if step < n and is_open[k]:
            if run_start < 0:
                run_start = step
        elif run_start >= 0:
            if best is None or step - run_start > best[1] - best[0]:
                best = (run_start, step)
            run_start = -1
    if best is None or best[1] - best[0] < GLIMPSE_BEAMS:
        return None
    first, last = (start + best[0]) % n, (start + best[1] - 1) % n
    middle = float(a[first] + wrap(np.asarray(a[last] - a[first])) / 2)
    near = float(min(r[(first - 1) % n], r[(last + 1) % n]))
    return near * np.array([np.cos(middle), np.sin(middle)])


def frontier(frame: Frame) -> np.ndarray | None:
    """Where to look behind what hides part of the room, when no exit is in sight: the
    discontinuity (:func:`~teachrl.tasks.navigation.laser.discontinuities`) with the largest
    jump, its near (occluding) edge, and the point :data:`FRONTIER_SIDE` beside it on the hidden
    side (robot frame); None when the scan has no discontinuity (the whole room is in view)."""
    r, a = scan(frame)
    rights, lefts = discontinuities(r, a)
    if not len(rights) and not len(lefts):
        return None
    n = len(r) - 1 if abs(float(a[-1] - a[0]) - 2 * np.pi) < 1e-6 else len(r)
    best: tuple[float, float, float] | None = None  # jump, edge angle, side angle
    x, y = r * np.cos(a), r * np.sin(a)
    for i, sign in [(int(i), 1.0) for i in rights] + [(int(i), -1.0) for i in lefts]:
        j = (i + 1) % n
        near, far = (i, j) if sign > 0 else (j, i)  # hidden beyond the edge, towards ``far``
        jump = float(r[far] - r[near])
        # A wall seen at a grazing angle parts its consecutive readings too, but the far one
        # lies on the line of the near ones: no edge hides anything there.
        before = (near - int(sign)) % n
        e = np.array([x[near] - x[before], y[near] - y[before]])
        d = np.array([x[far] - x[near], y[far] - y[near]])
        off_line = abs(float(e[0] * d[1] - e[1] * d[0])) / max(float(np.hypot(*e)), 1e-9)
        if off_line < EDGE_OFF_LINE:
            continue
        if best is None or jump > best[0]:
            offset = float(np.arctan2(FRONTIER_SIDE, max(float(r[near]), 1e-3)))
            best = (jump, float(r[near]), float(a[near]) + sign * offset)
    if best is None:
        return None
    _, distance, angle = best
    return distance * np.array([np.cos(angle), np.sin(angle)])


def way_target(frame: Frame) -> np.ndarray | None:
    """Where the robot heads (robot frame): through the nearest exit seen (:func:`door_target`),
    else towards a glimpse of one (:func:`glimpse`), else round the edge that hides most of the
    room (:func:`frontier`); None when there is nowhere to head."""
    door = nearest_door(frame)
    if door is not None:
        return door_target(door)
    seen = glimpse(frame)
    if seen is None:
        seen = frontier(frame)
    if seen is None and place(*scan(frame), RANGE_MAX) == "in-room":
        seen = open_space(frame)
    return seen


def open_space(frame: Frame) -> np.ndarray:
    """The farthest the robot could drive (robot frame): where to look from when nothing in
    view hides an exit (the door is edge-on, in a wall beside the robot)."""
    reach = clear_reach(frame)
    k = int(np.argmax(reach))
    return float(reach[k]) * np.array([np.cos(_HEADINGS[k]), np.sin(_HEADINGS[k])])


@predicate("way", "Dir")
def way(frame: Frame) -> list[tuple[str]]:
    """Which way the robot heads to leave the room: where the door says (as in
    ``doors_detected``), else towards a glimpse of an exit, else to look behind what hides part
    of the room; round what blocks the straight way (:func:`detour`)."""
    door = nearest_door(frame)
    if door is not None:
        return [(door_direction(door, frame),)]
    target = way_target(frame)
    return [] if target is None else [(head_direction(frame, target),)]


def head_direction(frame: Frame, target: np.ndarray) -> str:
    """front, left or right: the way to ``target`` (robot frame), round what blocks it."""
    turned = detour(frame, target)
    if turned is None:
        turned = float(np.arctan2(target[1], target[0]))
    return direction_of(turned, frame)


@predicate("obstacle", "Dir", "Dist")
def obstacle(frame: Frame) -> list[tuple[str, str]]:
    """Something within reach ahead in the robot's path. Only ``front, close`` is ever said:
    the robot turns on the spot, so nothing at its sides or farther ahead changes what it may
    do (every further atom would split r-states without changing the right action)."""
    return [("front", "close")] if path_distance(frame) < AHEAD else []


@predicate("askew")
def askew(frame: Frame) -> list[tuple[()]]:
    """Where the robot heads to leave (:func:`way_target`, round what blocks it) lies more than
    :data:`SLIGHT` off its heading: a turn here is ``sharp``. Without it, ``way(right)`` would
    mean both "a little to the right", where driving on also gets there, and "off to the
    side", where it does not, and a few demonstrations could not tell the two apart."""
    angle = way_angle(frame)
    return [()] if angle is not None and abs(angle) >= SLIGHT else []


PREDICATES = PredicateSet([doors_detected, way, place_of, obstacle, askew])


def way_angle(frame: Frame) -> float | None:
    """The bearing (rad, robot frame) of where the robot heads to leave, round what blocks the
    straight way there; None when there is nowhere to head (cached in the frame: ``askew``
    reads it for the r-state, and a turn's magnitude again for the same frame)."""
    if isinstance(frame, dict) and "_way_angle" in frame:
        return frame["_way_angle"]  # type: ignore[no-any-return]
    target = way_target(frame)
    angle = None
    if target is not None:
        turned = detour(frame, target)
        angle = float(np.arctan2(target[1], target[0])) if turned is None else turned
    if isinstance(frame, dict):
        frame["_way_angle"] = angle
    return angle


def turn_magnitude(frame: Frame) -> str:
    """slight when where the door says to head is near the heading, else sharp."""
    angle = way_angle(frame)
    return "slight" if angle is not None and abs(angle) < SLIGHT else "sharp"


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
