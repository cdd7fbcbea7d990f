"""Plane geometry for rooms: ray casting, point-in-polygon and clearances (numpy only).

The cheap practice simulator casts its laser with :func:`cast_rays`; the room generator checks
its starts and furniture with :func:`clearance`; success is :func:`inside_polygon` turning false.
Segments are arrays of shape (n, 2, 2): n segments of two (x, y) end points.
"""

from __future__ import annotations

import numpy as np


def cast_rays(
    origin: np.ndarray, angles: np.ndarray, segments: np.ndarray, range_max: float
) -> np.ndarray:
    """The range along each ray from ``origin`` at world ``angles`` to the first segment hit
    (``range_max`` when none is hit within it).

    >>> wall = np.array([[[2.0, -1.0], [2.0, 1.0]]])
    >>> cast_rays(np.zeros(2), np.array([0.0, np.pi]), wall, 10.0).round(3).tolist()
    [2.0, 10.0]
    """
    ranges = np.full(len(angles), float(range_max))
    if len(segments) == 0:
        return ranges
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (r, 2)
    a = segments[:, 0, :] - origin  # (s, 2)
    e = segments[:, 1, :] - segments[:, 0, :]  # (s, 2)
    # Solve origin + t d = p0 + u e for every ray and segment (Cramer's rule).
    denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # (r, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / denom
        u = (a[None, :, 0] * d[:, None, 1] - a[None, :, 1] * d[:, None, 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t > 1e-9) & (u >= 0.0) & (u <= 1.0)
    t = np.where(hit, t, np.inf)
    return np.minimum(ranges, t.min(axis=1))


def point_segment_distance(point: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance from ``point`` to each segment.

    >>> point_segment_distance(np.zeros(2), np.array([[[1.0, -1.0], [1.0, 1.0]]])).tolist()
    [1.0]
    """
    if len(segments) == 0:
        return np.zeros(0)
    p0 = segments[:, 0, :]
    e = segments[:, 1, :] - p0
    length2 = np.maximum((e**2).sum(axis=1), 1e-18)
    u = np.clip(((point - p0) * e).sum(axis=1) / length2, 0.0, 1.0)
    nearest = p0 + u[:, None] * e
    return np.asarray(np.linalg.norm(point - nearest, axis=1))


def clearance(point: np.ndarray, segments: np.ndarray) -> float:
    """Distance from ``point`` to the nearest segment (inf with none)."""
    distances = point_segment_distance(np.asarray(point, dtype=float), segments)
    return float(distances.min()) if len(distances) else float("inf")


def inside_polygon(point: np.ndarray, polygon: np.ndarray) -> bool:
    """Whether ``point`` lies inside the closed ``polygon`` (vertices, shape (n, 2)).

    >>> square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    >>> inside_polygon(np.array([0.5, 0.5]), square), inside_polygon(np.array([2.0, 0.5]), square)
    (True, False)
    """
    x, y = float(point[0]), float(point[1])
    xs, ys = polygon[:, 0], polygon[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    crosses = (ys > y) != (yn > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = xs + (y - ys) * (xn - xs) / (yn - ys)
    return bool(np.count_nonzero(crosses & (x < xint)) % 2 == 1)


def polygon_segments(polygon: np.ndarray) -> np.ndarray:
    """The closed boundary of a polygon as segments."""
    p = np.asarray(polygon, dtype=float)
    return np.stack([p, np.roll(p, -1, axis=0)], axis=1)


def wrap_angle(angle: float | np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return np.asarray((np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi)
