"""The room-exit expert and a scripted demonstrator that is a non-expert on purpose.

The expert knows the room (the ground truth): it plans the shortest way out on a grid (a
geodesic distance field from just past the doors, through the floor that the robot's disc fits
in), then turns towards the best heading a short step ahead and drives when it is lined up. The
simulated teacher uses it to judge and command; it is never a predicate.

The demonstrator plays a person steering the robot with a joystick: it follows one of several
strategies (``direct``: lines up closely before driving; ``sloppy``: drives when roughly lined
up and corrects on the way; ``look-around``: first turns on the spot to look round the room),
makes mistakes (a random r-action now and then), hesitates (stands still) and varies its speeds,
so its traces are sub-optimal and disagree with each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from weakref import WeakKeyDictionary

import gymnasium as gym
import numpy as np

from teachrl.core.demonstrations import DemonstratorConfig as NoisyDemonstratorConfig
from teachrl.core.demonstrations import Trace, demonstrations
from teachrl.core.predicates import Frame
from teachrl.core.relational import Atom
from teachrl.tasks.navigation import predicates as P
from teachrl.tasks.navigation.envs import STEP_TIME, room_of
from teachrl.tasks.navigation.geometry import wrap_angle
from teachrl.tasks.navigation.rooms import PAST_DOOR, ROBOT_RADIUS, Room

CELL = 0.1
"""Grid resolution (m) of the expert's plan."""
MARGIN = 0.07
"""Clearance (m) the plan keeps beyond the robot's radius."""
LOOKAHEAD = 0.6
"""How far ahead (m) the expert looks for the best heading."""
STRATEGIES = ("direct", "sloppy", "look-around")
TOLERANCE = {"direct": np.radians(12), "sloppy": np.radians(28), "look-around": np.radians(12)}
"""How far off the best heading each strategy still drives forward."""


@dataclass
class Plan:
    """A room's geodesic distance to the way out, on a grid."""

    origin: np.ndarray
    cost: np.ndarray
    """Metres to past a door from each cell (inf where the robot does not fit)."""

    def costs(self, points: np.ndarray) -> np.ndarray:
        """The cost at each of ``points`` (shape (n, 2); inf off the grid)."""
        ij = np.floor((np.asarray(points) - self.origin) / CELL).astype(int)
        inside = np.all((ij >= 0) & (ij < np.array(self.cost.shape)), axis=1)
        out = np.full(len(ij), np.inf)
        out[inside] = self.cost[ij[inside, 0], ij[inside, 1]]
        return out

    def at(self, point: np.ndarray) -> float:
        """The cost at a point (inf off the grid)."""
        ij = np.floor((np.asarray(point) - self.origin) / CELL).astype(int)
        if np.any(ij < 0) or ij[0] >= self.cost.shape[0] or ij[1] >= self.cost.shape[1]:
            return float("inf")
        return float(self.cost[ij[0], ij[1]])


_PLANS: WeakKeyDictionary[Room, Plan] = WeakKeyDictionary()


def plan(room: Room) -> Plan:
    """The room's plan (computed once per room)."""
    cached = _PLANS.get(room)
    if cached is not None:
        return cached
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    low, high = room.bounds()
    origin = low - 1.5
    shape = tuple(np.ceil((high + 1.5 - origin) / CELL).astype(int))
    xs = origin[0] + (np.arange(shape[0]) + 0.5) * CELL
    ys = origin[1] + (np.arange(shape[1]) + 0.5) * CELL
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    points = np.stack([gx.ravel(), gy.ravel()], axis=1)
    segments = room.obstacles
    clearance = np.full(len(points), np.inf)
    for a, b in segments:  # distance of every cell to every segment, one segment at a time
        clearance = np.minimum(clearance, _distance_to_segment(points, a, b))
    free = clearance >= ROBOT_RADIUS + MARGIN
    index = -np.ones(len(points), dtype=int)
    index[free] = np.arange(int(free.sum()))
    grid = index.reshape(shape)
    rows, cols, weights = [], [], []
    s0, s1 = shape
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = grid[: s0 - di, max(0, -dj) : s1 - max(0, dj)]
        b = grid[di:, max(0, dj) : s1 - max(0, -dj)]
        ok = (a >= 0) & (b >= 0)
        rows.append(a[ok])
        cols.append(b[ok])
        weights.append(np.full(int(ok.sum()), CELL * np.hypot(di, dj)))
    n = int(free.sum())
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    goals = []
    for (a, b), normal in zip(room.exits, room.normals, strict=True):
        past = (a + b) / 2 + normal * (PAST_DOOR + 0.3)
        ij = np.floor((past - origin) / CELL).astype(int)
        if grid[ij[0], ij[1]] >= 0:
            goals.append(int(grid[ij[0], ij[1]]))
    cost = np.full(len(points), np.inf)
    if goals and n:
        cost[free] = dijkstra(graph, directed=False, indices=goals, min_only=True)
    result = Plan(origin, cost.reshape(shape))
    _PLANS[room] = result
    return result


def _distance_to_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    e = b - a
    u = np.clip(((points - a) @ e) / max(float(e @ e), 1e-18), 0.0, 1.0)
    return np.asarray(np.linalg.norm(points - (a + u[:, None] * e), axis=1))


_HEADINGS = np.linspace(-np.pi, np.pi, 48, endpoint=False)


def best_heading(room: Room, pose: np.ndarray, scan: tuple[np.ndarray, np.ndarray]) -> float | None:
    """The world heading towards the cheapest point a short step ahead whose way the laser sees
    clear (None: no way out)."""
    route = plan(room)
    p = np.asarray(pose[:2], dtype=float)
    d = np.stack([np.cos(_HEADINGS), np.sin(_HEADINGS)], axis=1)
    halfway = route.costs(p + d * LOOKAHEAD / 2)
    ahead = np.where(
        np.isfinite(halfway) & _clear(pose, scan), route.costs(p + d * LOOKAHEAD), np.inf
    )
    best = int(np.argmin(ahead))
    return float(_HEADINGS[best]) if np.isfinite(ahead[best]) else None


def _clear(pose: np.ndarray, scan: tuple[np.ndarray, np.ndarray], reach: float = 0.3) -> np.ndarray:
    """For each of the candidate headings, whether the laser sees the robot's way clear."""
    r, a = scan
    world = a + pose[2]
    x, y = r * np.cos(world), r * np.sin(world)  # laser points around the robot
    c, s = np.cos(_HEADINGS)[:, None], np.sin(_HEADINGS)[:, None]
    along, across = x * c + y * s, -x * s + y * c
    hit = (along > 0) & (along < reach) & (np.abs(across) < ROBOT_RADIUS + 0.02)
    return np.asarray(~hit.any(axis=1))


@dataclass(frozen=True)
class _Situation:
    """What the expert's decision rests on in one frame."""

    error: float | None
    """The best heading less the robot's (None: no way out seen)."""
    blocked: bool
    """Something is about to touch the robot's way ahead."""
    freer: Atom
    """The turn towards the side the laser sees more room on."""


def _situation(frame: Frame) -> _Situation:
    room = frame["room"] if isinstance(frame["room"], Room) else room_of(frame["room"])
    pose = np.asarray(frame["pose"], dtype=float)
    r, a = P.scan(frame)
    heading = best_heading(room, pose, (r, a))
    freer = P.TURN_LEFT.atom if r[a > 0].mean() > r[a < 0].mean() else P.TURN_RIGHT.atom
    # The plan keeps clear of everything: only what is about to touch stops the expert.
    blocked = P.path_distance(frame, ROBOT_RADIUS + 0.02) < 0.25
    error = None if heading is None else float(wrap_angle(heading - pose[2]))
    return _Situation(error, blocked, freer)


def _decide(s: _Situation, tolerance: float) -> Atom:
    if s.error is None:  # off the plan (touching something): turn to the freer side
        return s.freer
    if abs(s.error) <= tolerance:  # lined up: drive, unless something is in the way
        return s.freer if s.blocked else P.FORWARD.atom
    return P.TURN_LEFT.atom if s.error > 0 else P.TURN_RIGHT.atom


def expert_action(frame: Frame, tolerance: float = TOLERANCE["direct"]) -> Atom:
    """The right r-action: turn towards the way out until lined up, then drive."""
    return _decide(_situation(frame), tolerance)


def acceptable_actions(frame: Frame) -> frozenset[Atom]:
    """The r-actions a person who knows the way out calls right: what a careful driver (the
    ``direct`` strategy) or one content with roughly lined up (``sloppy``) would do. Between
    their tolerances both driving on and turning towards the way are right."""
    s = _situation(frame)
    return frozenset(_decide(s, TOLERANCE[k]) for k in ("direct", "sloppy"))


# -- the non-expert demonstrator ---------------------------------------------------------------
@dataclass(frozen=True)
class DemonstratorConfig(NoisyDemonstratorConfig):
    """How a scripted non-expert demonstrates leaving a room."""

    known = STRATEGIES
    mistake: float = 0.08
    """Probability that a step takes a random r-action instead of the right one."""
    magnitude_noise: float = 0.3
    """Relative spread of a command's speeds around what the r-action would do."""


def demonstrate_once(
    env: gym.Env[dict[str, np.ndarray], np.ndarray],
    frame_of: object,
    rng: np.random.Generator,
    config: DemonstratorConfig,
    strategy: str,
) -> tuple[Trace, bool]:
    """One noisy demonstration on ``env``; ``frame_of(obs, time)`` makes frames."""
    make = frame_of  # the task's frame function
    obs, _ = env.reset(seed=int(rng.integers(2**31)))
    frame = make(obs, 0.0)  # type: ignore[operator]
    frames, actions, times = [frame], [], [0.0]
    success = False
    look = int(rng.integers(20, 45)) if strategy == "look-around" else 0
    look_sign = 1.0 if rng.random() < 0.5 else -1.0
    for step in range(config.max_steps):
        u = rng.random()
        if u < config.hesitation:
            command = np.zeros(2)
        else:
            if step < look:
                atom = P.TURN_LEFT.atom if look_sign > 0 else P.TURN_RIGHT.atom
            elif u < config.hesitation + config.mistake:
                atom = P.ACTIONS[int(rng.integers(len(P.ACTIONS)))].atom
            else:
                atom = expert_action(frame, TOLERANCE[strategy])
            if atom == P.FORWARD.atom and not P.applicable(atom, P.PREDICATES.rstate(frame)):
                atom = expert_action(frame, TOLERANCE[strategy])
            command = P.instantiate(atom, frame, rng)
            command *= max(0.3, 1.0 + config.magnitude_noise * rng.standard_normal())
            command = np.clip(command, -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step(command.astype(np.float32))
        t = (step + 1) * STEP_TIME
        frame = make(obs, t)  # type: ignore[operator]
        frames.append(frame)
        actions.append(command)
        times.append(t)
        if terminated or truncated:
            success = bool(info.get("is_success", False))
            break
    return Trace(frames, actions, times, meta={"strategy": strategy, "success": success}), success


def demonstrate(
    env: gym.Env[dict[str, np.ndarray], np.ndarray],
    count: int,
    rng: np.random.Generator,
    frame_of: object,
    config: DemonstratorConfig | None = None,
) -> list[Trace]:
    """``count`` demonstrations by the scripted non-expert, each with a strategy drawn at random."""
    config = config or DemonstratorConfig()
    return demonstrations(
        lambda strategy: demonstrate_once(env, frame_of, rng, config, strategy),
        count,
        config.strategies,
        config.tries,
        rng,
    )
