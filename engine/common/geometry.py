"""Small numpy geometry kernels: ring coordinates, minimum-area rectangles, point-in-polygon in bulk.

shapely 1.8 is slow per geometry for these (its minimum_rotated_rectangle costs 0.64 ms), so the hot
paths read a polygon's exterior ring once (from its WKB) and work on arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import threading

import numpy as np
import shapely
from shapely import vectorized
from shapely.geometry import Polygon

SHAPELY_2 = shapely.__version__.startswith("2")
if not SHAPELY_2:
    from shapely.geos import WKBWriter, lgeos


@dataclass(frozen=True)
class Rect:
    """An oriented rectangle: centre, direction of the long side (radians in [0, pi)), long and short side."""

    cx: float
    cy: float
    angle: float
    length: float
    width: float

    @property
    def aspect(self) -> float:
        return self.length / self.width if self.width > 0 else float("inf")

    @property
    def diagonal(self) -> float:
        return float(np.hypot(self.length, self.width))

    def corners(self) -> np.ndarray:
        """The four corners, counter-clockwise."""
        u = np.array([np.cos(self.angle), np.sin(self.angle)])
        v = np.array([-u[1], u[0]])
        half = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.5
        return np.array([self.cx, self.cy]) + half[:, :1] * self.length * u + half[:, 1:] * self.width * v


def exterior_xy(polygon: Polygon) -> np.ndarray:
    """Exterior ring as an (n, 2) array, without the closing repeat of the first point."""
    data = polygon.wkb
    if data[0] == 1 and int.from_bytes(data[1:5], "little") == 3:
        count = int.from_bytes(data[9:13], "little")
        xy = np.frombuffer(data, dtype="<f8", count=2 * count, offset=13).reshape(-1, 2)
    else:  # big-endian or 3-D WKB: rare, take the slow path
        xy = np.asarray(polygon.exterior.coords)[:, :2]
    return xy[:-1] if len(xy) > 1 and np.array_equal(xy[0], xy[-1]) else xy


def min_area_rect(xy: np.ndarray) -> Rect:
    """Minimum-area rectangle whose sides follow one of the ring's edge directions.

    Over a convex hull ring this is the exact minimum rotated rectangle (rotating calipers); over a
    footprint ring it is exact for convex and rectilinear footprints and close for the rest.
    """
    if len(xy) < 3:
        centre = xy.mean(axis=0)
        return Rect(float(centre[0]), float(centre[1]), 0.0, 0.0, 0.0)
    origin = xy.mean(axis=0)
    pts = xy - origin
    edges = np.roll(pts, -1, axis=0) - pts
    angles = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2.0)
    angles = np.unique(np.round(angles, 9))
    cos, sin = np.cos(angles), np.sin(angles)
    u = pts[:, 0:1] * cos + pts[:, 1:2] * sin          # (n, k) along each direction
    v = -pts[:, 0:1] * sin + pts[:, 1:2] * cos          # (n, k) across
    du, dv = u.max(axis=0) - u.min(axis=0), v.max(axis=0) - v.min(axis=0)
    best = int(np.argmin(du * dv))
    theta, a, b = angles[best], du[best], dv[best]
    mu = (u[:, best].max() + u[:, best].min()) / 2.0
    mv = (v[:, best].max() + v[:, best].min()) / 2.0
    cx = origin[0] + mu * np.cos(theta) - mv * np.sin(theta)
    cy = origin[1] + mu * np.sin(theta) + mv * np.cos(theta)
    if b > a:
        theta, a, b = theta + np.pi / 2.0, b, a
    return Rect(float(cx), float(cy), float(np.mod(theta, np.pi)), float(a), float(b))


def hull_rect(polygon: Polygon) -> Rect:
    """The exact minimum rotated rectangle of a polygon (through its convex hull)."""
    hull = polygon.convex_hull
    if not isinstance(hull, Polygon):
        xy = np.asarray(hull.coords)[:, :2] if hasattr(hull, "coords") else np.zeros((1, 2))
        return min_area_rect(xy)
    return min_area_rect(exterior_xy(hull))


def points_in_polygons(polygons: Sequence[Polygon], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """For each point, the index of the first polygon that contains it, or -1."""
    owner = np.full(len(x), -1, dtype=np.int64)
    if len(x) == 0:
        return owner
    order = np.argsort(x, kind="stable")
    xs = x[order]
    for index, polygon in enumerate(polygons):
        x0, y0, x1, y1 = polygon.bounds
        lo, hi = np.searchsorted(xs, x0, side="left"), np.searchsorted(xs, x1, side="right")
        if hi <= lo:
            continue
        candidates = order[lo:hi]
        candidates = candidates[(y[candidates] >= y0) & (y[candidates] <= y1) & (owner[candidates] < 0)]
        if len(candidates):
            inside = vectorized.contains(polygon, x[candidates], y[candidates])
            owner[candidates[inside]] = index
    return owner


@dataclass(frozen=True)
class Rings:
    """Many rings as one coordinate array: ring i is ``xy[offsets[i]:offsets[i + 1]]``."""

    xy: np.ndarray
    offsets: np.ndarray

    @classmethod
    def of(cls, arrays: Sequence[np.ndarray]) -> "Rings":
        counts = np.array([len(a) for a in arrays], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)])
        xy = np.concatenate(arrays).astype(float) if len(arrays) else np.zeros((0, 2))
        return cls(xy=xy.reshape(-1, 2), offsets=offsets)

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    def owner(self) -> np.ndarray:
        return np.repeat(np.arange(len(self.counts)), self.counts)

    def next_index(self) -> np.ndarray:
        """For each vertex, the index of the next vertex of its ring (wrapping)."""
        index = np.arange(len(self.xy)) + 1
        ends = self.offsets[1:][self.counts > 0]
        index[ends - 1] = self.offsets[:-1][self.counts > 0]
        return index


def exterior_rings(polygons: Sequence[Polygon]) -> Rings:
    return Rings.of([exterior_xy(p) for p in polygons])


def hull_rings(polygons: Sequence[Polygon]) -> Rings:
    arrays = []
    for polygon in polygons:
        hull = polygon.convex_hull
        arrays.append(exterior_xy(hull) if isinstance(hull, Polygon) else np.asarray(hull.coords)[:, :2])
    return Rings.of(arrays)


def areas_centroids(rings: Rings) -> np.ndarray:
    """(n, 3) unsigned area, cx, cy of each ring by the shoelace formula."""
    n = len(rings.counts)
    owner = rings.owner()
    base = rings.xy[rings.offsets[:-1][owner]] if len(owner) else np.zeros((0, 2))
    p = rings.xy - base
    q = p[rings.next_index()]
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area2 = np.bincount(owner, cross, minlength=n)
    mx = np.bincount(owner, (p[:, 0] + q[:, 0]) * cross, minlength=n)
    my = np.bincount(owner, (p[:, 1] + q[:, 1]) * cross, minlength=n)
    safe = np.where(np.abs(area2) > 1e-12, area2, 1.0)
    mean = np.stack([np.bincount(owner, p[:, k], minlength=n) / np.maximum(rings.counts, 1) for k in (0, 1)], 1)
    cx = np.where(np.abs(area2) > 1e-12, mx / (3.0 * safe), mean[:, 0])
    cy = np.where(np.abs(area2) > 1e-12, my / (3.0 * safe), mean[:, 1])
    first = rings.xy[rings.offsets[:-1].clip(max=max(len(rings.xy) - 1, 0))] if n else np.zeros((0, 2))
    return np.column_stack([np.abs(area2) / 2.0, cx + first[:, 0], cy + first[:, 1]])


def min_area_rects(rings: Rings) -> np.ndarray:
    """``min_area_rect`` of every ring at once: (n, 5) columns cx, cy, angle, length, width."""
    n, counts = len(rings.counts), rings.counts
    out = np.zeros((n, 5))
    if len(rings.xy) == 0:
        return out
    owner = rings.owner()
    mean = np.stack([np.bincount(owner, rings.xy[:, k], minlength=n) for k in (0, 1)], 1) / np.maximum(counts, 1)[:, None]
    pts = rings.xy - mean[owner]
    edge = pts[rings.next_index()] - pts
    theta = np.mod(np.arctan2(edge[:, 1], edge[:, 0]), np.pi / 2.0)
    reps = counts[owner]                                   # each edge meets every vertex of its ring
    pair_edge = np.repeat(np.arange(len(pts)), reps)
    pair_start = np.repeat(np.cumsum(reps) - reps, reps)
    pair_vertex = rings.offsets[:-1][owner[pair_edge]] + (np.arange(len(pair_edge)) - pair_start)
    cos, sin = np.cos(theta)[pair_edge], np.sin(theta)[pair_edge]
    x, y = pts[pair_vertex, 0], pts[pair_vertex, 1]
    u, v = x * cos + y * sin, -x * sin + y * cos
    starts = np.cumsum(reps) - reps
    umax, umin = np.maximum.reduceat(u, starts), np.minimum.reduceat(u, starts)
    vmax, vmin = np.maximum.reduceat(v, starts), np.minimum.reduceat(v, starts)
    area = (umax - umin) * (vmax - vmin)
    order = np.lexsort((area, owner))
    best = order[rings.offsets[:-1][counts > 0]]
    rows = np.flatnonzero(counts > 0)
    t, a, b = theta[best], (umax - umin)[best], (vmax - vmin)[best]
    mu, mv = (umax + umin)[best] / 2.0, (vmax + vmin)[best] / 2.0
    cx = mean[rows, 0] + mu * np.cos(t) - mv * np.sin(t)
    cy = mean[rows, 1] + mu * np.sin(t) + mv * np.cos(t)
    swap = b > a
    t = np.mod(np.where(swap, t + np.pi / 2.0, t), np.pi)
    out[rows] = np.column_stack([cx, cy, t, np.where(swap, b, a), np.where(swap, a, b)])
    return out


def rects_of(array: np.ndarray) -> list:
    """Rows of ``min_area_rects`` as Rect objects."""
    return [Rect(*map(float, row)) for row in array]


#: one GEOS WKB writer a thread (``outer_rings``)
_writers = threading.local()

def outer_rings(polygons: Sequence[Polygon]) -> Rings:
    """``geometry.exterior_rings`` of shapely polygons, the same arrays, about twice as fast: one GEOS WKB
    writer (per thread) for all of them instead of a new one per polygon (shapely 1.8's ``.wkb``)."""
    if SHAPELY_2:
        return exterior_rings(polygons)
    writer = getattr(_writers, "writer", None)
    if writer is None:
        writer = _writers.writer = WKBWriter(lgeos)
    arrays = []
    for polygon in polygons:
        data = writer.write(polygon)
        if data[0] == 1 and int.from_bytes(data[1:5], "little") == 3 and len(data) >= 13:
            count = int.from_bytes(data[9:13], "little")
            xy = np.frombuffer(data, dtype="<f8", count=2 * count, offset=13).reshape(-1, 2)
            arrays.append(xy[:-1] if len(xy) > 1 and np.array_equal(xy[0], xy[-1]) else xy)
        else:                                             # 3-D, big-endian, empty: the general path
            arrays.append(exterior_xy(polygon))
    return Rings.of(arrays)
