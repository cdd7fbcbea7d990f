"""What a 2D laser scan says about the room: discontinuities, doors, place and obstacles.

The paper's definition (section 3.1): "A discontinuity is defined as an abrupt variation in the
measured distance of two consecutive laser readings. A door is detected if a right discontinuity
(increased distance from two consecutive readings) is followed by a left discontinuity
(decreased distance from two consecutive readings). The door's orientation angle and distance
values are calculated by averaging the values of the right and left discontinuities angles and
distances." Beams are read in order of increasing angle (from the robot's right to its left),
so a door's right jamb is where the range jumps up and its left jamb where it drops.

Two choices are ours: what "abrupt" means (:func:`discontinuities`: a jump larger than
:data:`JUMP` plus :data:`JUMP_SLOPE` times the nearer range, because along a wall seen at a
grazing angle consecutive readings part by more the farther they are), and which pairs are doors
(:data:`DOOR_WIDTH`: the jambs' points must be a door's width apart, which rejects the gap
behind a reflex corner or between two pieces of furniture far apart; :data:`DOOR_DEPTH`: the
gap must open well beyond its jambs, which rejects the gap between furniture and the wall).
A door whose gap shows a wall behind it rather than open space (an L-shaped room's door onto its
own other wing) is found by a third: a gap in one straight wall whose readings all lie beyond
that wall (:func:`wall_openings`). Everything here reads the scan alone (ranges at angles
relative to the heading), as on the real robot.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

JUMP = 0.4
"""Least jump (m) between consecutive readings that counts as a discontinuity."""
JUMP_SLOPE = 0.3
"""Added to :data:`JUMP` per metre of the nearer reading (grazing walls part with range)."""
DOOR_WIDTH = (0.55, 2.2)
"""Distance (m) between a door's two jamb points: narrower or wider pairs are not doors."""
DOOR_DEPTH = 1.5
"""How far (m) beyond its jambs a door's gap must reach: a door opens onto the space past the
wall, a gap between two pieces of furniture onto the wall just behind them."""


@dataclass(frozen=True)
class DetectedDoor:
    """A door found in a scan, in the robot's frame (x forward, y left)."""

    angle: float
    """Mean of the two discontinuities' angles (rad, 0 ahead, positive to the left)."""
    distance: float
    """Mean of the two discontinuities' ranges (m)."""
    right: tuple[float, float]
    """The right jamb's point (x, y)."""
    left: tuple[float, float]
    """The left jamb's point (x, y)."""
    depth: float = 0.0
    """The longest reading through the gap (m): an exit opens onto space the laser does not
    reach; an opening back into a room shows its far wall."""
    opening: bool = False
    """Found as a gap in one straight wall whose readings all lie beyond that wall
    (:func:`wall_openings`): the laser sees past the room's boundary there, so it is a way out
    even where what lies past it is in range."""

    @property
    def width(self) -> float:
        """Distance between the jambs (m)."""
        return float(np.hypot(self.left[0] - self.right[0], self.left[1] - self.right[1]))

    def is_exit(self, range_max: float) -> bool:
        """Whether the door leads out: its gap opens onto space the laser does not reach, or it
        is an opening in a straight wall (:attr:`opening`)."""
        return self.opening or self.depth >= range_max - 1e-3

    @property
    def point(self) -> np.ndarray:
        """The door as the paper places it: at its mean angle and distance."""
        return self.distance * np.array([np.cos(self.angle), np.sin(self.angle)])


def _cyclic(ranges: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A 360° scan whose last beam repeats the first is read without the repeat."""
    span = float(angles[-1] - angles[0])
    if len(angles) > 2 and abs(span - 2 * np.pi) < 1e-6:
        return ranges[:-1], angles[:-1]
    return ranges, angles


def discontinuities(ranges: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices i where the step from beam i to beam i+1 is a right (jump up) or a left (drop)
    discontinuity; a full circle wraps around.

    >>> r = np.array([2.0, 2.0, 9.0, 9.0, 2.0, 2.0])
    >>> [a.tolist() for a in discontinuities(r, np.linspace(-0.5, 0.5, 6))]
    [[1], [3]]
    """
    given = len(ranges)
    ranges, angles = _cyclic(np.asarray(ranges, float), np.asarray(angles, float))
    full = len(ranges) != given
    following = np.roll(ranges, -1)
    step = following - ranges
    threshold = JUMP + JUMP_SLOPE * np.minimum(ranges, following)
    right, left = step > threshold, step < -threshold
    if not full:  # no wrap from the last beam to the first
        right[-1] = left[-1] = False
    return np.flatnonzero(right), np.flatnonzero(left)


def detect_doors(ranges: np.ndarray, angles: np.ndarray) -> list[DetectedDoor]:
    """Every door in a scan: a right discontinuity followed by a left one (no other
    discontinuity between), its jambs a door's width apart.

    Where the space behind a door holds something the laser reaches (the room's own other wing
    behind a door in an L's cut-away corner), the gap shows two steps on one side (near jamb to
    that far wall, far wall to open space): the pair of the inner steps is then no door's width
    apart, and the jambs are one step further out on that side, when every reading between
    them lies beyond both, the two jambs are no discontinuity apart themselves (both ends of
    one wall's gap) and less than half the view apart (from inside, a door never fills more).

    Where nothing escapes through the gap at all, the door may still be a wall opening
    (:func:`wall_openings`): a door found above that is one is marked so, and the openings
    found nowhere else are added.

    >>> angles = np.radians(np.arange(-10, 11, 2.0))
    >>> ranges = np.where(np.abs(angles) < 0.1, 20.0, 3.0)
    >>> [round(d.distance, 2) for d in detect_doors(ranges, angles)]
    [3.0]
    """
    full_ranges, full_angles = np.asarray(ranges, float), np.asarray(angles, float)
    r, a = _cyclic(full_ranges, full_angles)
    n = len(r)
    full = n != len(full_ranges)
    rights, lefts = discontinuities(full_ranges, full_angles)
    events = sorted([(int(i), "R") for i in rights] + [(int(i), "L") for i in lefts])
    doors = []
    for k, (j, kind) in enumerate(events):
        if kind != "L":
            continue
        i, before = events[k - 1]  # the previous discontinuity (wrapping on a full circle)
        if before != "R" or (k == 0 and not full):
            continue
        door = _door(r, a, i, (j + 1) % n)
        if door is None:  # a far wall behind part of the gap: one more step on a side
            m = len(events)
            options = []
            if (full or k + 1 < m) and events[(k + 1) % m][1] == "L":
                options.append((k - 1, k + 1))
            if (full or k > 1) and events[(k - 2) % m][1] == "R":
                options.append((k - 2, k))
                if (k - 2, k + 1) not in options and (k - 1, k + 1) in options:
                    options.append((k - 2, k + 1))
            for first, last in options:
                jr, jl = events[first % m][0], (events[last % m][0] + 1) % n
                inner = r[np.arange(jr + 1, jr + 1 + (jl - jr - 1) % n) % n]
                near, far = sorted((r[jr], r[jl]))
                arc = (a[jl] - a[jr]) % (2 * np.pi)
                if (
                    arc < np.pi
                    and inner.size
                    and inner.min() > far + JUMP
                    and far - near <= JUMP + JUMP_SLOPE * near
                    and _beyond(r, a, jr, jl) > BEHIND
                    and _one_wall(r, a, jr, jl)
                ):
                    door = _door(r, a, jr, jl)
                    if door is not None:
                        break
        if door is not None:
            doors.append(door)
    openings = wall_openings(full_ranges, full_angles)
    for k, door in enumerate(doors):  # a gap found above may be an opening onto a far wall
        match = next((o for o in openings if _same(o, (door.right, door.left))), None)
        if match is not None:
            doors[k] = replace(door, opening=True)
            openings.remove(match)
    return doors + openings


OPENING_ARC = np.radians(90)
"""Widest view (rad) of a wall opening (:func:`wall_openings`): from nearer than its width it
is no longer a door ahead but a doorway around the robot, which :func:`place` tells."""
OPENING_BEAMS = 3
"""Readings before a jamb (besides the jamb's own) that must lie on one straight line for a
gap to be looked at as a wall opening (:func:`wall_openings`)."""
OPENING_WALL = 0.5
"""How far (m) the straight wall must be seen to go on beyond each jamb of a wall opening. The
room generator keeps every door 0.5 m from its wall's ends; a piece of furniture rarely offers
so much face beside a gap, and two rarely line up over it."""
OPENING_FIT = 0.08
"""How far (m) any reading of those two stretches of wall may lie off the line fitted through
them all (the laser's range noise is 0.03 m)."""


def wall_openings(ranges: np.ndarray, angles: np.ndarray) -> list[DetectedDoor]:
    """Doors that are gaps in a straight wall through which the laser sees something *beyond
    that wall* (:attr:`DetectedDoor.opening`).

    A door in a wall of an L's cut-away corner opens onto the room's own other wing: its gap
    shows that wing's outer wall, 0.5-3 m behind, too little a jump in range for a
    discontinuity at that distance, and nothing escapes through it. What still marks it is the
    geometry: the readings beside both jambs lie on one straight line (the wall), and every
    reading between them lies at least :data:`BEHIND` beyond that line, outside the room. A
    piece of furniture or a corner is in front of the walls it hides, never behind them.

    >>> angles = np.radians(np.arange(-30, 31, 2.0))
    >>> ranges = 3.0 / np.cos(angles)          # a wall 3 m ahead ...
    >>> gap = np.abs(3.0 * np.tan(angles)) < 0.5
    >>> ranges[gap] = 4.2 / np.cos(angles[gap])  # ... with a 1 m gap onto a wall 1.2 m behind
    >>> [(round(d.distance, 1), d.opening) for d in wall_openings(ranges, angles)]
    [(3.0, True)]
    """
    r, a = _cyclic(np.asarray(ranges, float), np.asarray(angles, float))
    n = len(r)
    full = n != len(ranges)
    pts = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    out: list[DetectedDoor] = []
    # A left jamb starts a straight run whose previous reading lies beyond it: the same test
    # read the other way round.
    breaks_in = np.zeros(n, bool)
    breaks_in[n - 1 - _breaks_out(pts[::-1], full)] = True
    for i in _breaks_out(pts, full):
        steps = np.arange(2, n if full else n - i)
        arcs = (a[(i + steps) % n] - a[i]) % (2 * np.pi)
        steps = steps[
            : int(np.argmax(arcs >= OPENING_ARC)) if np.any(arcs >= OPENING_ARC) else None
        ]
        widths = np.linalg.norm(pts[(i + steps) % n] - pts[i], axis=1)
        fit = (widths >= DOOR_WIDTH[0]) & (widths <= DOOR_WIDTH[1]) & breaks_in[(i + steps) % n]
        for step in steps[fit]:
            jl = int((i + step) % n)
            if _beyond(r, a, i, jl) <= BEHIND or not _one_straight_wall(pts, i, jl):
                continue
            if _frames_a_wall(pts, r, i, jl):
                break
            arc = (a[jl] - a[i]) % (2 * np.pi)
            door = DetectedDoor(
                float((a[i] + arc / 2 + np.pi) % (2 * np.pi) - np.pi),
                float((r[i] + r[jl]) / 2),
                (float(pts[i][0]), float(pts[i][1])),
                (float(pts[jl][0]), float(pts[jl][1])),
                float(np.max(r[np.arange(i + 1, i + step) % n])),
                opening=True,
            )
            if not any(_same(door, (d.right, d.left)) for d in out):
                out.append(door)
            break
    return out


def _breaks_out(pts: np.ndarray, full: bool) -> np.ndarray:
    """Beams ``i`` that end a straight run of :data:`OPENING_BEAMS` + 1 readings, the next
    reading lying more than :data:`BEHIND` beyond that run's line (the right jamb of a gap in
    a wall)."""
    n = len(pts)
    x, y = np.tile(pts[:, 0], 2), np.tile(pts[:, 1], 2)  # beam k + n is beam k again
    ends = np.arange(OPENING_BEAMS, n if full else n - 1)
    first = ends - OPENING_BEAMS
    dx, dy = x[ends] - x[first], y[ends] - y[first]
    length = np.maximum(np.hypot(dx, dy), 1e-9)

    def side(k: np.ndarray) -> np.ndarray:  # signed distance of beam k's point from the line
        return (dx * (y[k] - y[first]) - dy * (x[k] - x[first])) / length

    robot = (dx * -y[first] + dy * x[first]) / length  # the robot's (the origin's) side
    straight = np.ones(len(ends), bool)
    for k in range(1, OPENING_BEAMS):
        straight &= np.abs(side(first + k)) < WALL_OFF
    ahead = -np.sign(robot) * side(ends + 1)
    return ends[straight & (ahead > BEHIND)]


def _one_straight_wall(pts: np.ndarray, jr: int, jl: int) -> bool:
    """Whether the readings beside both jambs (beams ``jr`` and ``jl``), for at least
    :data:`OPENING_WALL` along the wall on each side, lie on one straight line (within
    :data:`OPENING_FIT` of the line fitted through them all). The jambs themselves are left out:
    seen at a slant, a jamb's reading can fall on the wall's end face, a thickness behind."""
    n = len(pts)
    u = pts[jl] - pts[jr]
    u = u / max(float(np.hypot(*u)), 1e-9)
    beside: list[np.ndarray] = []
    for jamb, way in ((jr, -1), (jl, 1)):
        along = way * u
        for step in range(1, n // 4):
            q = pts[(jamb + way * step) % n]
            d = float((q - pts[jamb]) @ along)
            if d < -WALL_OFF:
                return False
            beside.append(q)
            if d >= OPENING_WALL:
                break
        else:
            return False
    p = np.asarray(beside)
    centred = p - p.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    return bool(np.max(np.abs(centred @ normal)) <= OPENING_FIT)


FRAMED = 0.15
"""How near (m) the surface seen past a "wall"'s far end must come to the line of the surface
seen through its gap for that "wall" to be furniture framing it (:func:`_frames_a_wall`)."""


def _frames_a_wall(pts: np.ndarray, r: np.ndarray, jr: int, jl: int) -> bool:
    """Whether the straight "wall" either side of a gap is something standing in front of the
    surface seen through the gap: past that wall's end on a side, the laser meets that same
    surface again (a row of cabinets with a gap, 0.5 m in front of the room's wall). A room's
    wall ends at a corner (the next wall comes nearer) or where something else is seen beyond
    it (the L's other wing past its inner corner), never at the surface behind its door."""
    n = len(pts)
    gap = np.arange(jr + 1, jr + 1 + (jl - jr - 1) % n) % n
    gap = gap[r[gap] < r.max() - 1e-6]  # what the laser reached through the gap
    if len(gap) < 2:
        return False
    behind = pts[gap].mean(axis=0)  # a point of that surface
    centred = pts[gap] - behind
    far = np.linalg.svd(centred, full_matrices=False)[2][-1]
    if np.max(np.abs(centred @ far)) > OPENING_FIT:  # not one surface: nothing to compare
        return False
    u = pts[jl] - pts[jr]
    u = u / max(float(np.hypot(*u)), 1e-9)
    normal = np.array([-u[1], u[0]])
    for jamb, way in ((jr, -1), (jl, 1)):
        for step in range(1, n // 4):
            q = pts[(jamb + way * step) % n]
            if abs(float((q - pts[jamb]) @ normal)) > WALL_OFF:  # the wall's end on this side
                if abs(float((q - behind) @ far)) < FRAMED:
                    return True
                break
    return False


def _same(door: DetectedDoor, jambs: tuple[tuple[float, float], tuple[float, float]]) -> bool:
    """Whether either of a door's jambs lies within half a door's least width of the same
    jamb of ``jambs`` (the same gap, found twice)."""
    near = DOOR_WIDTH[0] / 2
    return bool(
        np.hypot(door.right[0] - jambs[0][0], door.right[1] - jambs[0][1]) < near
        or np.hypot(door.left[0] - jambs[1][0], door.left[1] - jambs[1][1]) < near
    )


BEHIND = 0.4
"""How far (m) every reading through a door must lie beyond the line of its jambs when the gap
shows a far wall: the room's own wall behind a door is outside the room, a piece of furniture
in front of the wall is inside."""


def _beyond(r: np.ndarray, a: np.ndarray, jr: int, jl: int) -> float:
    """The least distance (m) by which the readings between jambs ``jr`` and ``jl`` lie beyond
    the line through the two jamb points (negative: in front of it, on the robot's side)."""
    n = len(r)
    idx = np.arange(jr + 1, jr + 1 + (jl - jr - 1) % n) % n
    pr = r[jr] * np.array([np.cos(a[jr]), np.sin(a[jr])])
    pl = r[jl] * np.array([np.cos(a[jl]), np.sin(a[jl])])
    d = pl - pr
    normal = np.array([d[1], -d[0]]) / max(float(np.hypot(*d)), 1e-9)
    if normal @ pr < 0:  # point it away from the robot
        normal = -normal
    points = np.stack([r[idx] * np.cos(a[idx]), r[idx] * np.sin(a[idx])], axis=1)
    return float(np.min((points - pr) @ normal))


WALL_BEAMS = 3
"""Beams beside each jamb that must lie on the line of the two jambs (one wall, broken by the
door) when the gap shows a far wall."""
WALL_OFF = 0.12
"""How far (m) those beams may lie off that line."""


def _one_wall(r: np.ndarray, a: np.ndarray, jr: int, jl: int) -> bool:
    """Whether the readings just outside both jambs lie on the line through the jamb points:
    both jambs end one straight wall, as a door's do (two pieces of furniture framing a view
    of the wall seldom line up so)."""
    n = len(r)
    pr = r[jr] * np.array([np.cos(a[jr]), np.sin(a[jr])])
    pl = r[jl] * np.array([np.cos(a[jl]), np.sin(a[jl])])
    d = (pl - pr) / max(float(np.hypot(*(pl - pr))), 1e-9)
    idx = np.concatenate(
        [np.arange(jr - WALL_BEAMS, jr) % n, np.arange(jl + 1, jl + 1 + WALL_BEAMS) % n]
    )
    points = np.stack([r[idx] * np.cos(a[idx]), r[idx] * np.sin(a[idx])], axis=1)
    off = (points - pr) @ np.array([-d[1], d[0]])
    return bool(np.all(np.abs(off) < WALL_OFF))


def _door(r: np.ndarray, a: np.ndarray, jr: int, jl: int) -> DetectedDoor | None:
    """The door between jamb beams ``jr`` and ``jl`` (the near readings either side of the
    gap), or None when the jambs are no door's width apart or the gap opens onto nothing far."""
    n = len(r)
    pr = r[jr] * np.array([np.cos(a[jr]), np.sin(a[jr])])
    pl = r[jl] * np.array([np.cos(a[jl]), np.sin(a[jl])])
    width = float(np.linalg.norm(pl - pr))
    if not DOOR_WIDTH[0] <= width <= DOOR_WIDTH[1]:
        return None
    gap = r[np.arange(jr + 1, jr + 1 + (jl - jr - 1) % n) % n]
    depth = float(np.max(gap, initial=0.0))
    if depth < max(r[jr], r[jl]) + DOOR_DEPTH:
        return None
    # The mean of the two angles, taken along the gap (from the right jamb round to the left
    # one): from inside a doorway the jambs are on opposite sides, and only the gap says
    # whether the door is ahead or behind.
    arc = (a[jl] - a[jr]) % (2 * np.pi)
    mean = (a[jr] + arc / 2 + np.pi) % (2 * np.pi) - np.pi
    return DetectedDoor(
        float(mean),
        float((r[jr] + r[jl]) / 2),
        (float(pr[0]), float(pr[1])),
        (float(pl[0]), float(pl[1])),
        depth,
    )


def open_arc(ranges: np.ndarray, angles: np.ndarray, range_max: float) -> float:
    """The widest run of consecutive beams that met nothing, as an angle (rad)."""
    r, a = _cyclic(np.asarray(ranges, float), np.asarray(angles, float))
    is_open = r >= range_max - 1e-3
    if is_open.all():
        return 2 * np.pi
    start = int(np.argmin(is_open))  # a closed beam: runs do not wrap past it
    run = best = 0
    for o in np.roll(is_open, -start):
        run = run + 1 if o else 0
        best = max(best, run)
    step = float(np.mean(np.diff(a))) if len(a) > 1 else 0.0
    return best * step


DOORWAY_REACH = 0.9
"""Range (m) within which both jambs lie when the robot stands in a doorway."""
OUTSIDE_ARC = np.radians(175)
"""Past a door the room's wall hides less than half the view: the open arc exceeds this. From
inside, a door never opens more than half the view."""
DOORWAY_ARC = np.radians(100)
"""Between the jambs the open arc is about half the view; in the room it is narrower."""


def in_doorway(ranges: np.ndarray, angles: np.ndarray, range_max: float) -> bool:
    """Between two jambs: close returns on opposite sides, about half the view open between."""
    r, a = np.asarray(ranges, float), np.asarray(angles, float)
    if not DOORWAY_ARC <= open_arc(r, a, range_max) <= OUTSIDE_ARC:
        return False
    na = a[r < DOORWAY_REACH]
    if len(na) < 2:
        return False
    spread = np.abs((na[:, None] - na[None, :] + np.pi) % (2 * np.pi) - np.pi)
    return bool(spread.max() > np.radians(140))


def place(ranges: np.ndarray, angles: np.ndarray, range_max: float) -> str:
    """``in-room``, ``in-doorway`` or ``outside``, from the scan alone."""
    if open_arc(ranges, angles, range_max) > OUTSIDE_ARC:
        return "outside"
    if in_doorway(ranges, angles, range_max):
        return "in-doorway"
    return "in-room"
