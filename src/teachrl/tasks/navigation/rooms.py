"""Rooms to exit: a seeded generator of four families, and rooms read from a person's file.

A :class:`Room` is walls (segments, with gaps where the doors are), exits (the door segments,
closing the gaps), furniture (polygons) and a start pose. The robot has left the room when its
centre has crossed an exit and stands :data:`PAST_DOOR` beyond it: that definition needs no
outline, so any floor plan with its exits marked is a room.

Families (``--rooms``):

- ``plain``: rectangular, 4-12 m a side, one door 0.8-1.5 m wide in any wall;
- ``furnished``: plain plus 2-6 pieces of furniture, never within reach of the door;
- ``l-shaped``: an L (a rectangle with a corner cut away), one door;
- ``many-doors``: plain with 2-3 doors in different walls; any exit counts.

Every start is inside, clear of walls and furniture, and not facing a door.

A room file is ir-sim's own world YAML (its walls ``linestring`` obstacles, its furniture
``polygon`` obstacles, the robot's ``state`` the start) with one more top-level key, ``exits``:
the door segments. See ``docs/navigation.md`` and :func:`load_room_file`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teachrl.errors import UserError
from teachrl.tasks.navigation.geometry import (
    cast_rays,
    clearance,
    inside_polygon,
    polygon_segments,
    wrap_angle,
)

ROBOT_RADIUS = 0.12
"""Radius (m) of the robot's disc (a small differential-drive base, TurtleBot-sized)."""
WALL_THICKNESS = 0.1
"""Thickness (m) of every wall."""
PAST_DOOR = 0.3
"""How far (m) beyond an exit the robot's centre must be to count as outside."""
START_CLEARANCE = 0.5
"""Least distance (m) from a start to any wall or furniture."""
NOT_FACING = np.radians(60)
"""A start's heading is at least this far from the direction of every door."""
FAMILIES = ("plain", "furnished", "l-shaped", "many-doors")


@dataclass(eq=False)
class Room:
    """A floor plan with its exits and a start pose (metres, radians)."""

    walls: np.ndarray
    """Wall segments, shape (n, 2, 2)."""
    exits: np.ndarray
    """Door segments, shape (k, 2, 2): the gaps in the walls."""
    furniture: list[np.ndarray] = field(default_factory=list)
    """Polygons, each of shape (m, 2)."""
    start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Start pose (x, y, heading)."""
    outline: np.ndarray | None = None
    """The floor's polygon, when known (generated rooms): drawing only."""
    family: str = "file"
    name: str = ""
    normals: np.ndarray = field(init=False)
    """Each exit's unit normal, pointing out of the room."""

    def __post_init__(self) -> None:
        self.walls = np.asarray(self.walls, dtype=float).reshape(-1, 2, 2)
        self.exits = np.asarray(self.exits, dtype=float).reshape(-1, 2, 2)
        self.start = np.asarray(self.start, dtype=float)
        closed = np.concatenate([self.walls, self.exits])
        normals = []
        for a, b in self.exits:
            e = b - a
            n = np.array([-e[1], e[0]]) / max(float(np.linalg.norm(e)), 1e-12)
            centre = (a + b) / 2
            # The inside is the side from which every ray meets a wall or an exit; when both
            # sides are shut in (a closet or another room behind the door), the side the start
            # can walk to without crossing a wall or an exit.
            inner, outer = (enclosed(centre + k * n * 0.05, closed) for k in (-1, 1))
            if inner == outer:
                inner = _reachable(self.start[:2], centre - n * 0.05, closed)
            normals.append(n if inner else -n)
        self.normals = np.asarray(normals, dtype=float).reshape(-1, 2)

    @property
    def obstacles(self) -> np.ndarray:
        """Every segment a laser beam or the robot can hit: the sides of the walls (each
        :data:`WALL_THICKNESS` thick about its line) and of the furniture."""
        cached = getattr(self, "_obstacles", None)
        if cached is None:
            parts = [polygon_segments(p) for p in (*self.wall_polygons(), *self.furniture)]
            cached = np.concatenate([p.reshape(-1, 2, 2) for p in parts], axis=0)
            self._obstacles = cached
        return cached

    def wall_polygons(self) -> list[np.ndarray]:
        """Each wall as a rectangle :data:`WALL_THICKNESS` thick about its line: a doorway is a
        short passage between two jambs, as in a building (a wall of no thickness would let the
        robot stand in its line and see along it)."""
        polygons = []
        for a, b in self.walls:
            e = b - a
            length = float(np.linalg.norm(e))
            if length < 1e-9:
                continue
            n = np.array([-e[1], e[0]]) / length * WALL_THICKNESS / 2
            polygons.append(np.array([a - n, b - n, b + n, a + n]))
        return polygons

    @property
    def door_centres(self) -> np.ndarray:
        """The middle of each exit, shape (k, 2)."""
        return np.asarray(self.exits.mean(axis=1))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower-left and upper-right corners of everything in the room."""
        points = np.concatenate([self.walls.reshape(-1, 2), self.exits.reshape(-1, 2)])
        return points.min(axis=0), points.max(axis=0)

    def outside(self, position: np.ndarray) -> bool:
        """Whether ``position`` lies past an exit: on the far side of a door, from the start,
        at least :data:`PAST_DOOR` from it, and across no wall from it."""
        p = np.asarray(position[:2], dtype=float)
        for (a, b), normal in zip(self.exits, self.normals, strict=True):
            centre = (a + b) / 2
            depth = float(np.dot(p - centre, normal))
            if depth < PAST_DOOR:
                continue
            # Beyond this door's line: outside if the way back to the door crosses no wall.
            if not _blocked(p, centre + normal * 0.05, self.walls):
                return True
        return False

    def collides(self, position: np.ndarray, radius: float = ROBOT_RADIUS) -> bool:
        """Whether a disc of ``radius`` at ``position`` touches a wall or furniture."""
        p = np.asarray(position[:2], dtype=float)
        if clearance(p, self.obstacles) < radius:
            return True
        return any(inside_polygon(p, poly) for poly in self.furniture)


_PROBE_ANGLES = np.linspace(-np.pi, np.pi, 360, endpoint=False)


def enclosed(point: np.ndarray, segments: np.ndarray) -> bool:
    """Whether every ray from ``point`` meets one of ``segments`` (the point is shut in)."""
    return bool(np.all(cast_rays(np.asarray(point, float), _PROBE_ANGLES, segments, 1e4) < 1e4))


def _blocked(p: np.ndarray, q: np.ndarray, segments: np.ndarray) -> bool:
    """Whether the straight line from p to q crosses any segment."""
    d = q - p
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return False
    angle = np.array([np.arctan2(d[1], d[0])])
    return bool(cast_rays(p, angle, segments, length)[0] < length - 1e-9)


def _reachable(
    start: np.ndarray, goal: np.ndarray, segments: np.ndarray, step: float = 0.1
) -> bool:
    """Whether ``goal`` can be reached from ``start`` without crossing ``segments``: a flood
    fill on a grid of ``step`` from the start, within the segments' bounds (rooms of any shape;
    a straight line of sight fails in an L)."""
    points = segments.reshape(-1, 2)
    low, high = points.min(axis=0) - step, points.max(axis=0) + step
    origin = np.asarray(start, dtype=float)
    target = np.asarray(goal, dtype=float)

    def meets(p: np.ndarray, q: np.ndarray) -> bool:
        # A segment touched at the far end blocks too: a grid point on a wall's or an exit's
        # line would otherwise be a way through it.
        d = q - p
        length = float(np.linalg.norm(d))
        angle = np.array([np.arctan2(d[1], d[0])])
        return bool(cast_rays(p, angle, segments, length + 1.0)[0] <= length + 1e-9)

    seen = {(0, 0)}
    frontier = [(0, 0)]
    while frontier:
        i, j = frontier.pop()
        here = origin + step * np.array([i, j])
        if np.linalg.norm(here - target) <= step and not meets(here, target):
            return True
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            cell = (i + di, j + dj)
            there = origin + step * np.array(cell)
            if cell in seen or np.any(there < low) or np.any(there > high):
                continue
            if not meets(here, there):
                seen.add(cell)
                frontier.append(cell)
    return False


# -- the generator -------------------------------------------------------------------------
def _walls_with_doors(outline: np.ndarray, doors: dict[int, list[tuple[float, float]]]) -> tuple:
    """Split the outline's edges at the doors: (wall segments, door segments).

    ``doors`` maps an edge index to (centre along the edge in metres, width) pairs."""
    walls, exits = [], []
    n = len(outline)
    for k in range(n):
        a, b = outline[k], outline[(k + 1) % n]
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        cuts = sorted((c - w / 2, c + w / 2) for c, w in doors.get(k, []))
        at = 0.0
        for lo, hi in cuts:
            walls.append([a + u * at, a + u * lo])
            exits.append([a + u * lo, a + u * hi])
            at = hi
        walls.append([a + u * at, b])
    return np.asarray(walls, dtype=float), np.asarray(exits, dtype=float)


def _rectangle(rng: np.random.Generator, low: float = 4.0, high: float = 12.0) -> np.ndarray:
    w, h = rng.uniform(low, high, size=2)
    return np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float)


def _l_shape(rng: np.random.Generator) -> np.ndarray:
    w, h = rng.uniform(6.0, 12.0, size=2)
    cx, cy = rng.uniform(0.35, 0.6) * w, rng.uniform(0.35, 0.6) * h
    return np.array([[0, 0], [w, 0], [w, h - cy], [w - cx, h - cy], [w - cx, h], [0, h]])


def _place_doors(
    outline: np.ndarray, count: int, rng: np.random.Generator
) -> dict[int, list[tuple[float, float]]]:
    """``count`` doors 0.8-1.5 m wide, in different edges, at least 0.5 m from the corners."""
    n = len(outline)
    lengths = [float(np.linalg.norm(outline[(k + 1) % n] - outline[k])) for k in range(n)]
    edges = [k for k in range(n) if lengths[k] >= 2.6]
    chosen = rng.choice(edges, size=min(count, len(edges)), replace=False)
    doors: dict[int, list[tuple[float, float]]] = {}
    for k in chosen:
        width = float(rng.uniform(0.8, 1.5))
        centre = float(rng.uniform(0.5 + width / 2, lengths[k] - 0.5 - width / 2))
        doors[int(k)] = [(centre, width)]
    return doors


def _furniture(
    outline: np.ndarray, walls: np.ndarray, exits: np.ndarray, rng: np.random.Generator
) -> list[np.ndarray]:
    """2-6 boxes inside the room, apart from each other and the walls by at least 0.6 m (the
    robot passes between them) and never within 1.8 m of a door."""
    pieces: list[np.ndarray] = []
    want = int(rng.integers(2, 7))
    low, high = outline.min(axis=0), outline.max(axis=0)
    centres = exits.mean(axis=1)
    for _ in range(200):
        if len(pieces) == want:
            break
        size = rng.uniform(0.4, 1.4, size=2)
        centre = rng.uniform(low + 0.8, high - 0.8)
        angle = rng.uniform(0, np.pi)
        c, s = np.cos(angle), np.sin(angle)
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * size / 2
        poly = corners @ np.array([[c, s], [-s, c]]) + centre
        if not all(inside_polygon(p, outline) for p in poly):
            continue
        if np.min(np.linalg.norm(centres - centre, axis=1)) < 1.8 + float(size.max()):
            continue
        sides = polygon_segments(poly)
        gaps = (
            [clearance(p, walls) for p in poly]
            + [clearance(p, polygon_segments(q)) for q in pieces for p in poly]
            + [clearance(p, sides) for q in pieces for p in q]
        )
        if min(gaps) < 0.6:
            continue
        pieces.append(poly)
    return pieces


def _start(room: Room, outline: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A pose inside, clear of everything, not facing any door."""
    low, high = outline.min(axis=0), outline.max(axis=0)
    obstacles = room.obstacles
    for _ in range(1000):
        p = rng.uniform(low, high)
        if not inside_polygon(p, outline) or clearance(p, obstacles) < START_CLEARANCE:
            continue
        if any(inside_polygon(p, poly) for poly in room.furniture):
            continue
        bearings = [np.arctan2(*(c - p)[::-1]) for c in room.door_centres]
        for _ in range(20):
            heading = float(rng.uniform(-np.pi, np.pi))
            if all(abs(float(wrap_angle(heading - b))) >= NOT_FACING for b in bearings):
                return np.array([p[0], p[1], heading])
    raise RuntimeError("no start found")  # pragma: no cover - rooms are large enough


def generate_room(family: str, rng: np.random.Generator) -> Room:
    """A random room of ``family`` (see the module docstring)."""
    if family not in FAMILIES:
        raise UserError(f"unknown room family {family!r}; choose from {', '.join(FAMILIES)}")
    outline = _l_shape(rng) if family == "l-shaped" else _rectangle(rng)
    count = int(rng.integers(2, 4)) if family == "many-doors" else 1
    walls, exits = _walls_with_doors(outline, _place_doors(outline, count, rng))
    room = Room(walls, exits, outline=outline, family=family)
    if family == "furnished":
        room.furniture = _furniture(outline, walls, exits, rng)
    room.start = _start(room, outline, rng)
    return room


# -- rooms from files ------------------------------------------------------------------------
def _points(value: Any, what: str, path: Path) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UserError(f"{path}: {what} must be a list of [x, y] points") from None
    if array.ndim != 2 or array.shape[1] != 2 or len(array) < 2:
        raise UserError(f"{path}: {what} must be a list of at least two [x, y] points")
    if not np.all(np.isfinite(array)):
        raise UserError(f"{path}: {what} must be finite numbers")
    return array


def _mapping(value: Any, what: str, path: Path) -> dict[str, Any]:
    """``value`` when it is a YAML mapping (an empty one for nothing), else a one-line error."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise UserError(f"{path}: {what} must be a mapping (key: value), not {value!r}")
    return value


def _listed(value: Any, what: str, path: Path) -> list[Any]:
    """``value`` when it is a YAML list (an empty one for nothing), else a one-line error."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise UserError(f"{path}: {what} must be a list, not {value!r}")
    return value


def room_from_world(world: dict[str, Any], path: Path) -> Room:
    """A room from a parsed ir-sim world YAML with ``exits``; raises a one-line UserError."""
    if not isinstance(world, dict):
        raise UserError(f"{path}: not an ir-sim world (expected a mapping at the top)")
    if not {"exits", "obstacle", "robot", "world"} & set(world):  # a policy given as a room
        raise UserError(
            f"{path}: not a room file (no 'obstacle', 'exits', 'robot' or 'world'); give an "
            "ir-sim world YAML with its doors under 'exits', or a family name"
        )
    exits_raw = _listed(world.get("exits"), "'exits' (each exit a pair of [x, y] points)", path)
    if not exits_raw:
        raise UserError(f"{path}: the room has no door: mark its doors under 'exits'")
    exits = np.asarray([_points(e, "each exit", path)[:2] for e in exits_raw])
    walls: list[np.ndarray] = []
    furniture: list[np.ndarray] = []
    for n, obstacle in enumerate(_listed(world.get("obstacle"), "'obstacle'", path)):
        shape = _mapping(_mapping(obstacle, f"obstacle {n}", path).get("shape"), "a shape", path)
        kind = shape.get("name")
        if kind == "linestring":
            v = _points(shape.get("vertices"), f"obstacle {n}'s vertices", path)
            walls.extend(np.stack([v[:-1], v[1:]], axis=1))
        elif kind == "polygon":
            furniture.append(_points(shape.get("vertices"), f"obstacle {n}'s vertices", path))
        else:
            raise UserError(
                f"{path}: obstacle {n} is a {kind!r}; a room's walls are 'linestring' and its "
                "furniture 'polygon' obstacles"
            )
    if not walls:
        raise UserError(f"{path}: the room has no walls ('linestring' obstacles)")
    robots = world.get("robot") or []
    robot = robots[0] if isinstance(robots, list) and robots else robots
    state = robot.get("state") if isinstance(robot, dict) else None
    try:
        xyh = [float(v) for v in state][:3] if isinstance(state, list) else []
    except (TypeError, ValueError):
        xyh = []
    if len(xyh) < 2 or not np.all(np.isfinite(xyh)):
        raise UserError(f"{path}: give the start as the robot's state: [x, y, heading] in numbers")
    start = np.array([xyh[0], xyh[1], xyh[2] if len(xyh) > 2 else 0.0])
    room = Room(np.asarray(walls), exits, furniture, start, family="file", name=path.stem)
    validate_room(room, str(path))
    return room


EXIT_ON_WALL = 0.1
"""How far (m) an exit's ends may lie from a wall or furniture (a jamb): a door's ends are
where its walls stop, and a wall's face is half its thickness off its line."""


def _distance_to_walls(q: np.ndarray, walls: np.ndarray) -> float:
    """The distance from point ``q`` to the nearest of the segments (walls, furniture edges)."""
    a, b = walls[:, 0], walls[:, 1]
    d = b - a
    t = np.clip(
        np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0, 1
    )
    return float(np.min(np.linalg.norm(a + t[:, None] * d - q, axis=1)))


def validate_room(room: Room, where: str) -> None:
    """Refuse a room the robot could not start in or leave, with a one-line UserError."""
    p = room.start[:2]
    if room.collides(p, ROBOT_RADIUS):
        raise UserError(
            f"{where}: the start ({p[0]:g}, {p[1]:g}) is inside a wall or furniture; move it"
        )
    for a, b in room.exits:
        if np.linalg.norm(b - a) < 2 * ROBOT_RADIUS + 0.1:
            raise UserError(f"{where}: the exit {a.tolist()}-{b.tolist()} is too narrow to pass")
        # A door is a gap in a wall: its two ends are where the wall stops. One floating in the
        # room (crossed by driving over the floor) or outside it would be a success never earned.
        if (
            len(room.obstacles)
            and max(_distance_to_walls(q, room.obstacles) for q in (a, b)) > EXIT_ON_WALL
        ):
            raise UserError(
                f"{where}: the exit {a.tolist()}-{b.tolist()} is no gap in a wall: put its two "
                "ends where a wall stops on either side of the doorway"
            )
        inner = np.array([a + 0.1 * (b - a), b - 0.1 * (b - a)])
        if _blocked(inner[0], inner[1], room.walls):
            raise UserError(f"{where}: a wall crosses the exit {a.tolist()}-{b.tolist()}")
        # A wall laid along the doorway, or furniture standing in it, crosses no line: the
        # robot must fit somewhere in the doorway.
        if all(room.collides(a + t * (b - a)) for t in np.linspace(0.0, 1.0, 41)):
            raise UserError(
                f"{where}: the exit {a.tolist()}-{b.tolist()} is blocked (a wall along it, or "
                "furniture in it): the robot fits nowhere in the doorway"
            )
    # Closed: every ray from the start meets a wall, furniture or an exit.
    if not enclosed(p, np.concatenate([room.obstacles, room.exits])):
        raise UserError(f"{where}: the room is not closed: close its walls or mark the gap an exit")


def load_room_file(path: Path) -> Room:
    """Read and validate a room file (ir-sim world YAML with ``exits``)."""
    import yaml

    try:
        text = Path(path).read_text("utf-8")
    except OSError as exc:
        raise UserError(f"cannot read room file {path}: {exc.strerror}") from None
    try:
        world = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        raise UserError(f"{path}: not valid YAML{line}") from None
    return room_from_world(world, Path(path))


RoomSource = Callable[[np.random.Generator], Room]
"""What an environment draws its rooms from: a family's generator or a fixed file."""


def room_source(rooms: str | Path | Sequence[Room]) -> RoomSource:
    """Where an environment's rooms come from: a family name, a room file, or given rooms."""
    if isinstance(rooms, (list, tuple)):
        fixed = list(rooms)
        return lambda rng: fixed[int(rng.integers(len(fixed)))]
    text = str(rooms)
    if not text.strip():
        raise UserError(f"--rooms is empty; give a family ({', '.join(FAMILIES)}) or a room file")
    if text in FAMILIES:
        return lambda rng: generate_room(text, rng)
    if text.endswith((".yaml", ".yml")) or Path(text).exists():
        room = load_room_file(Path(text))
        return lambda rng: room
    raise UserError(
        f"--rooms {text!r} is neither a family ({', '.join(FAMILIES)}) nor a room file (.yaml)"
    )


def irsim_world(room: Room, config: dict[str, Any]) -> dict[str, Any]:
    """The ir-sim world YAML (as a dict) of ``room``, with the robot described by ``config``."""
    low, high = room.bounds()
    margin = 12.0  # open floor around the room: beams through a door meet nothing
    size = high - low + 2 * margin
    # Vertices are in the obstacle's frame, placed at its state (ir-sim's default is [1, 1, 0]).
    at = {"state": [0.0, 0.0, 0.0], "kinematics": {"name": "static"}}
    obstacles: list[dict[str, Any]] = [
        {"shape": {"name": "polygon", "vertices": poly.tolist()}, **at}
        for poly in (*room.wall_polygons(), *room.furniture)
    ]
    robot = dict(config)
    robot["state"] = [float(v) for v in room.start]
    return {
        "world": {
            "height": float(size[1]),
            "width": float(size[0]),
            "offset": [float(low[0] - margin), float(low[1] - margin)],
            "step_time": float(config.get("step_time", 0.1)),
            "sample_time": float(config.get("step_time", 0.1)),
            "collision_mode": "stop",
        },
        "robot": [{k: v for k, v in robot.items() if k != "step_time"}],
        "obstacle": obstacles,
    }
