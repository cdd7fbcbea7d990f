"""A top view of a room-exit frame: walls, doors, furniture, the robot, its laser and the doors
it detects (what ``teachrl evaluate --task navigation --video out.gif`` shows)."""

from __future__ import annotations

from typing import Any

import numpy as np

from teachrl.core.predicates import Frame
from teachrl.tasks.navigation import predicates as P
from teachrl.tasks.navigation.envs import RANGE_MAX, room_of
from teachrl.tasks.navigation.rooms import ROBOT_RADIUS

SIZE = 360
"""Picture height and width in pixels."""
_FIGURE: dict[str, Any] = {}
_GREY = np.array([0.5, 0.5, 0.5, 1.0])
_RED = np.array([1.0, 0.0, 0.0, 1.0])


def draw_frame(frame: Frame, size: int = SIZE) -> np.ndarray:
    """An RGB ``uint8`` picture (size x size x 3) of ``frame``: the room from above, the laser's
    beams (grey, red where they meet nothing), the robot (blue disc, its heading) and every door
    the laser detects (orange: the jambs and the door's mean point)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    figure = _FIGURE.get("figure")
    if figure is None or _FIGURE.get("size") != size:
        figure = Figure(figsize=(size / 100, size / 100), dpi=100)
        FigureCanvasAgg(figure)
        _FIGURE.update(figure=figure, size=size)
    figure.clear()
    ax = figure.add_axes((0, 0, 1, 1))
    ax.set_aspect("equal")
    ax.axis("off")
    pose = np.asarray(frame["pose"], dtype=float)
    try:
        room = room_of(frame["room"])
    except KeyError:
        room = None
    if room is not None:
        for a, b in room.walls:
            ax.plot([a[0], b[0]], [a[1], b[1]], color="black", lw=2)
        for a, b in room.exits:
            ax.plot([a[0], b[0]], [a[1], b[1]], color="limegreen", lw=3, alpha=0.6)
        for poly in room.furniture:
            ax.fill(poly[:, 0], poly[:, 1], color="saddlebrown", alpha=0.7)
        low, high = room.bounds()
        ax.set_xlim(low[0] - 1.5, high[0] + 1.5)
        ax.set_ylim(low[1] - 1.5, high[1] + 1.5)
    r, a = P.scan(frame)
    c, s = np.cos(a + pose[2]), np.sin(a + pose[2])
    hits = r < RANGE_MAX - 1e-3
    shown = np.minimum(r, 4.0)  # misses drawn short so the room stays in view
    ends = np.stack([pose[0] + shown * c, pose[1] + shown * s], axis=1)
    beams = np.stack([np.broadcast_to(pose[:2], ends.shape), ends], axis=1)
    colours = np.where(hits[:, None], _GREY, _RED)
    # One collection for all beams: drawn as one artist, a live view can afford it per frame.
    ax.add_collection(LineCollection(list(beams), colors=colours, linewidths=0.4, alpha=0.5))
    ax.add_patch(_disc(pose[:2], ROBOT_RADIUS))
    ax.plot(
        [pose[0], pose[0] + 0.4 * np.cos(pose[2])],
        [pose[1], pose[1] + 0.4 * np.sin(pose[2])],
        color="navy",
        lw=2,
    )
    rot = np.array([[np.cos(pose[2]), -np.sin(pose[2])], [np.sin(pose[2]), np.cos(pose[2])]])
    for door in P.doors(frame):
        jambs = np.array([door.right, door.left]) @ rot.T + pose[:2]
        mid = door.point @ rot.T + pose[:2]
        ax.plot(jambs[:, 0], jambs[:, 1], "o", color="darkorange", ms=5)
        ax.plot([mid[0]], [mid[1]], "*", color="darkorange", ms=10)
    state = str(P.PREDICATES.rstate(frame))
    ax.text(0.01, 0.01, state, transform=ax.transAxes, fontsize=6, color="black")
    figure.canvas.draw()
    image = np.asarray(figure.canvas.buffer_rgba())[..., :3]  # type: ignore[attr-defined]
    return image.copy()


def _disc(centre: np.ndarray, radius: float) -> Any:
    from matplotlib.patches import Circle

    return Circle((float(centre[0]), float(centre[1])), radius, color="royalblue")
