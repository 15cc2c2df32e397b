"""Plane geometry shared by the scenario validator, the world, the renderer and the agent (poses,
angles, the unicycle's arc, which the follower plans with and the odometry's slip reports).

Pure functions over numpy arrays; all coordinates are metres in the world frame (x east, y north).
Polygons are ``float64[N, 2]`` vertex arrays, counter-clockwise unless stated, without a repeated
closing vertex.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

Point = tuple[float, float]


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped to (-pi, pi]."""
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi  # in [-pi, pi)
    return math.pi if wrapped == -math.pi else wrapped


def wrap_angles(angles: np.ndarray) -> np.ndarray:
    """``angles`` (rad, an array) wrapped to [-pi, pi), elementwise."""
    return (angles + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class Pose2:
    """A planar pose ``T_a_b``: frame b's origin (m) and heading (rad, counter-clockwise from +x)
    in frame a. Headings are kept as given; :meth:`wrapped` and :func:`wrap_angle` bring them to
    (-pi, pi] where they are reported."""

    x: float
    y: float
    theta: float

    def compose(self, other: Pose2) -> Pose2:
        """``self * other`` (``T_a_b * T_b_c = T_a_c``): ``other`` expressed in this pose's frame,
        mapped to the outer frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2(
            self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y, self.theta + other.theta
        )

    def inverse(self) -> Pose2:
        """``T_b_a`` for this ``T_a_b``: ``pose.compose(pose.inverse())`` is the identity."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2(-c * self.x - s * self.y, s * self.x - c * self.y, -self.theta)

    def between(self, other: Pose2) -> Pose2:
        """``T_b_c = T_a_b^-1 * T_a_c``: ``other`` (in frame a) seen from this pose (the difference
        taken before the rotation, which keeps small motions exact)."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx, dy = other.x - self.x, other.y - self.y
        return Pose2(c * dx + s * dy, -s * dx + c * dy, other.theta - self.theta)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Points (float[N, 2] or float[2], m) in frame b mapped to frame a."""
        p = np.asarray(points, dtype=float)
        c, s = math.cos(self.theta), math.sin(self.theta)
        x, y = p[..., 0], p[..., 1]
        return np.stack([self.x + c * x - s * y, self.y + s * x + c * y], axis=-1)

    def wrapped(self) -> Pose2:
        """The same pose with its heading in (-pi, pi]."""
        return Pose2(self.x, self.y, wrap_angle(self.theta))


def box_corners(center: Point, size: Point, angle: float) -> np.ndarray:
    """Corners of a rotated box, counter-clockwise: float64[4, 2] in metres.

    ``size`` is (length along the box's own x axis, width along its y axis); ``angle`` in radians.
    """
    hx, hy = size[0] / 2.0, size[1] / 2.0
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(angle), math.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    return local @ rotation.T + np.asarray(center, dtype=float)


def wall_rectangles(points: np.ndarray | list[Point], thickness: float) -> list[np.ndarray]:
    """The solid rectangles of a wall polyline: one float64[4, 2] per segment.

    Each segment is extended by ``thickness / 2`` past both ends (square caps), so consecutive
    segments overlap at their joint and a closed polyline has no gaps at its corners. A zero-length
    segment is the limit of that rule: an axis-aligned square of side ``thickness``.
    """
    pts = np.asarray(points, dtype=float)
    rects: list[np.ndarray] = []
    half = thickness / 2.0
    for a, b in itertools.pairwise(pts):
        d = b - a
        length = float(np.hypot(d[0], d[1]))
        t = d / length if length > 1e-12 else np.array([1.0, 0.0])
        n = np.array([-t[1], t[0]])
        a2, b2 = a - t * half, b + t * half
        rects.append(np.array([a2 - n * half, b2 - n * half, b2 + n * half, a2 + n * half]))
    return rects


def polygon_area(polygon: np.ndarray) -> float:
    """Signed area (m^2): positive when the vertices run counter-clockwise."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def counter_clockwise(polygon: np.ndarray) -> np.ndarray:
    """The same polygon with counter-clockwise vertex order."""
    return polygon if polygon_area(polygon) >= 0 else polygon[::-1].copy()


def _segments_cross(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> bool:
    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (d1 * d2 < 0) and (d3 * d4 < 0)


def polygon_is_simple(polygon: np.ndarray) -> bool:
    """True when no two non-adjacent edges cross and the area is non-zero."""
    n = len(polygon)
    if n < 3 or abs(polygon_area(polygon)) < 1e-12:
        return False
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if _segments_cross(polygon[i], polygon[(i + 1) % n], polygon[j], polygon[(j + 1) % n]):
                return False
    return True


def point_in_polygon(point: Point, polygon: np.ndarray) -> bool:
    """Even-odd rule; points exactly on an edge may go either way."""
    x, y = point
    inside = False
    n = len(polygon)
    for i in range(n):
        x1, y1 = polygon[i]
        x2, y2 = polygon[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            x_cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < x_cross:
                inside = not inside
    return inside


def distance_to_segments(point: Point, polygon: np.ndarray) -> float:
    """Distance (m) from a point to the boundary of a polygon."""
    p = np.asarray(point, dtype=float)
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    ab = b - a
    denom = np.maximum((ab * ab).sum(axis=1), 1e-300)
    t = np.clip(((p - a) * ab).sum(axis=1) / denom, 0.0, 1.0)
    closest = a + ab * t[:, None]
    return float(np.min(np.hypot(*(closest - p).T)))


def circle_overlaps_polygon(center: Point, radius: float, polygon: np.ndarray) -> bool:
    """True when a disc and a polygon share area."""
    return point_in_polygon(center, polygon) or distance_to_segments(center, polygon) < radius


def is_convex(polygon: np.ndarray) -> bool:
    """True for a convex polygon (either orientation)."""
    d = np.roll(polygon, -1, axis=0) - polygon
    cross = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    return bool(np.all(cross >= -1e-12) or np.all(cross <= 1e-12))


def triangulate(polygon: np.ndarray) -> list[np.ndarray]:
    """Ear-clipping triangulation of a simple polygon: float64[3, 2] triangles, counter-clockwise."""
    poly = counter_clockwise(np.asarray(polygon, dtype=float))
    index = list(range(len(poly)))
    triangles: list[np.ndarray] = []

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    guard = 0
    while len(index) > 3 and guard < 10 * len(poly) ** 2:
        guard += 1
        for k in range(len(index)):
            i0, i1, i2 = index[k - 1], index[k], index[(k + 1) % len(index)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if cross(a, b, c) <= 1e-15:
                continue
            tri = np.array([a, b, c])
            if any(point_in_polygon((poly[j][0], poly[j][1]), tri) for j in index if j not in (i0, i1, i2)):
                continue
            triangles.append(tri)
            del index[k]
            break
    triangles.append(poly[index])
    return triangles


def unicycle_arc(pose: Pose2, v: float, w: float, times: np.ndarray) -> np.ndarray:
    """float64[T, 2]: the robot's centre at ``times`` (float[T], s from now) under the unicycle
    ``(v, w)``."""
    if abs(w) < 1e-9:
        heading = np.full(times.shape, pose.theta)
        return np.column_stack([pose.x + v * times * np.cos(heading), pose.y + v * times * np.sin(heading)])
    heading = pose.theta + w * times
    return np.column_stack(
        [
            pose.x + v / w * (np.sin(heading) - math.sin(pose.theta)),
            pose.y - v / w * (np.cos(heading) - math.cos(pose.theta)),
        ]
    )
