"""The block's medial axis in its canonical frame, and the (along, across) coordinates it defines.

The canonical frame puts the block's minimum rotated rectangle at the origin with its long side on x.
A near-rectangular block (area / rectangle area >= ``straight_fill``) gets a straight axis along x, as
GlobalMapper does. Any other block (concave, L-shaped, curved) gets a *chord axis*: the midpoints of
``samples`` vertical chords through the block (at each x the chord nearest the previous midpoint, so the
axis follows one arm of an L), smoothed once, extended to both ends of the rectangle. Its width W is the
mean chord length. This needs no straight skeleton (CGAL), and it is exact to invert wherever a point's
nearest axis point lies inside a segment; the axis is smooth, so the wedges at its vertices are thin.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Tuple

import numpy as np
from shapely.geometry import Polygon


@dataclass(frozen=True)
class Axis:
    """A polyline in the canonical frame with its arc length and the block width across it."""

    points: np.ndarray  # (k, 2), k >= 2
    width: float

    @property
    def segment_lengths(self) -> np.ndarray:
        return np.hypot(*np.diff(self.points, axis=0).T)

    @property
    def length(self) -> float:
        return float(self.segment_lengths.sum())

    def to_axis(self, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length s, signed offset t (left of the axis > 0) and tangent angle at each point."""
        a, b = self.points[:-1], self.points[1:]
        d = b - a
        seg = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        u = d / seg[:, None]
        rel = xy[:, None, :] - a[None, :, :]                       # (n, k, 2)
        along = (rel * u[None]).sum(-1)                             # (n, k)
        across = rel[..., 1] * u[None, :, 0] - rel[..., 0] * u[None, :, 1]
        k = len(seg)
        low = np.where(np.arange(k) == 0, -np.inf, 0.0)
        high = np.where(np.arange(k) == k - 1, np.inf, seg)
        clamped = np.clip(along, low, high)
        gap = np.hypot(along - clamped, across)
        best = np.argmin(gap, axis=1)
        rows = np.arange(len(xy))
        start = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
        s = start[best] + clamped[rows, best]
        t = np.where(across[rows, best] >= 0.0, 1.0, -1.0) * gap[rows, best]
        tangent = np.arctan2(u[best, 1], u[best, 0])
        return s, t, tangent

    def from_axis(self, s: np.ndarray, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Canonical points at arc length s and offset t, and the tangent angle there."""
        a, b = self.points[:-1], self.points[1:]
        d = b - a
        seg = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        u = d / seg[:, None]
        normal = np.column_stack([-u[:, 1], u[:, 0]])
        start = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
        index = np.clip(np.searchsorted(start, s, side="right") - 1, 0, len(seg) - 1)
        local = s - start[index]
        xy = a[index] + u[index] * local[:, None] + normal[index] * t[:, None]
        return xy, np.arctan2(u[index, 1], u[index, 0])


def _chords(rings: List[np.ndarray], x: float) -> np.ndarray:
    """Inside intervals [(y0, y1), ...] of the vertical line at x (even-odd rule over all rings)."""
    ys = []
    for ring in rings:
        p, q = ring, np.roll(ring, -1, axis=0)
        cross = (p[:, 0] <= x) != (q[:, 0] <= x)
        if cross.any():
            pc, qc = p[cross], q[cross]
            ys.append(pc[:, 1] + (x - pc[:, 0]) * (qc[:, 1] - pc[:, 1]) / (qc[:, 0] - pc[:, 0]))
    if not ys:
        return np.zeros((0, 2))
    y = np.sort(np.concatenate(ys))
    return y[: len(y) // 2 * 2].reshape(-1, 2)


def medial_axis(block: Polygon, length: float, width: float, samples: int = 16,
                straight_fill: float = 0.9) -> Axis:
    """The axis of a block given in its canonical frame; ``length``/``width`` are its rectangle sides."""
    half = length / 2.0
    if block.area >= straight_fill * length * width or samples < 2:
        return Axis(np.array([[-half, 0.0], [half, 0.0]]), width)
    rings = [np.asarray(block.exterior.coords)[:-1, :2]] + [np.asarray(r.coords)[:-1, :2] for r in block.interiors]
    xs = -half + (np.arange(samples) + 0.5) * length / samples
    mids, lengths, previous = [], [], None
    for x in xs:
        chords = _chords(rings, x)
        if len(chords) == 0:
            continue
        centre = chords.mean(axis=1)
        pick = int(np.argmax(chords[:, 1] - chords[:, 0])) if previous is None else \
            int(np.argmin(np.abs(centre - previous)))
        previous = centre[pick]
        mids.append((x, previous))
        lengths.append(chords[pick, 1] - chords[pick, 0])
    if len(mids) < 2:
        return Axis(np.array([[-half, 0.0], [half, 0.0]]), width)
    mid = np.array(mids)
    y = mid[:, 1].copy()
    y[1:-1] = 0.25 * mid[:-2, 1] + 0.5 * mid[1:-1, 1] + 0.25 * mid[2:, 1]
    points = np.vstack([[-half, y[0]], np.column_stack([mid[:, 0], y]), [half, y[-1]]])
    return Axis(points, float(np.mean(lengths)))
