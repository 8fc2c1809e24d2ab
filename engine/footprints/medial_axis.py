"""The block's medial axis in its canonical frame, and the (along, across) coordinates it defines.

The canonical frame puts the block's minimum rotated rectangle at the origin with its long side on x.
A near-rectangular block (area / rectangle area >= ``straight_fill``) gets a straight axis along x, as
GlobalMapper does. Any other block (concave, L-shaped, curved) gets a *chord axis*: the midpoints of
``samples`` vertical chords through the block (at each x the chord nearest the previous midpoint, so the
axis follows one arm of an L), smoothed once, extended to both ends of the rectangle. Its width W is the
mean chord length. This needs no straight skeleton (CGAL). Offsets run along normals blended between
the bisectors at the axis vertices, so the (s, t) coordinates are exactly invertible, bends included.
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

    def _frames(self):
        """Segment starts, directions, lengths, start arc lengths, and the unit normals at both ends.

        The normal at an inner vertex is the bisector of its two segments' normals; along a segment the
        normal is blended linearly between its end normals, so offsets sweep the wedge at a bend
        continuously and the map (s, t) -> point is the same both ways.
        """
        a, d = self.points[:-1], np.diff(self.points, axis=0)
        seg = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        normal = np.column_stack([-d[:, 1], d[:, 0]]) / seg[:, None]
        vertex = np.vstack([normal[:1], normal[:-1] + normal[1:], normal[-1:]])
        vertex /= np.maximum(np.hypot(vertex[:, 0], vertex[:, 1]), 1e-12)[:, None]
        start = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
        return a, d, seg, start, vertex[:-1], vertex[1:]

    def to_axis(self, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length s, offset t (left of the axis > 0) and tangent angle at each point.

        Solves p = a + lam d + t ((1 - lam) n_a + lam n_b) for (lam, t) on every segment (a quadratic in
        lam) and keeps the segment where lam is inside it with the smallest |t|.
        """
        a, d, seg, start, na, nb = self._frames()
        q = xy[:, None, :] - a[None]                                   # (n, k, 2)
        delta = nb - na

        def cross(u, v):
            return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

        qa, qd = cross(q, na[None]), cross(q, delta[None])
        A = np.broadcast_to(cross(d, delta)[None], qa.shape)
        B = cross(d, na)[None] - qd
        C = -qa
        disc = B * B - 4 * A * C
        real = disc >= -1e-12 * np.maximum(B * B, 1e-12)
        root = np.sqrt(np.maximum(disc, 0.0))
        linear = np.abs(A) < 1e-9 * np.maximum(np.abs(B), 1e-12)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam_lin = np.where(np.abs(B) > 1e-15, -C / B, 0.0)
            lam1 = np.where(linear, lam_lin, (-B + root) / (2 * A))
            lam2 = np.where(linear, lam_lin, (-B - root) / (2 * A))
        k = len(seg)
        low = np.where(np.arange(k) == 0, -np.inf, -1e-9)
        high = np.where(np.arange(k) == k - 1, np.inf, 1.0 + 1e-9)

        def offset(lam):
            m = na[None] + lam[..., None] * delta[None]
            r = q - lam[..., None] * d[None]
            t = (r * m).sum(-1) / np.maximum((m * m).sum(-1), 1e-12)
            residual = np.hypot(*(r - t[..., None] * m).transpose(2, 0, 1))
            return t, residual

        scale = 1e-6 * max(float(seg.sum()), 1.0)
        best_t = np.full(qa.shape, np.inf)
        best_lam = np.zeros(qa.shape)
        for lam in (lam1, lam2):
            ok = real & np.isfinite(lam) & (lam >= low) & (lam <= high)
            t, residual = offset(np.where(ok, lam, 0.0))
            t = np.where(ok & (residual <= scale), t, np.inf)
            better = np.abs(t) < np.abs(best_t)
            best_t, best_lam = np.where(better, t, best_t), np.where(better, lam, best_lam)
        segment = np.argmin(np.abs(best_t), axis=1)
        rows = np.arange(len(xy))
        lam = np.clip(best_lam[rows, segment], low[segment], high[segment])
        t = best_t[rows, segment]
        lost = ~np.isfinite(t)
        if lost.any():   # outside the swept region (far beyond a sharp bend): nearest point of the axis
            s_near, t_near, seg_near = self._nearest(xy[lost])
            lam[lost], t[lost], segment[lost] = (s_near - start[seg_near]) / seg[seg_near], t_near, seg_near
        s = start[segment] + lam * seg[segment]
        tangent = np.arctan2(d[segment, 1], d[segment, 0])
        return s, t, tangent

    def _nearest(self, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length, signed distance and segment of each point's nearest axis point."""
        a, d, seg, start, _, _ = self._frames()
        u = d / seg[:, None]
        rel = xy[:, None, :] - a[None]
        along = np.clip((rel * u[None]).sum(-1), 0.0, seg[None])
        foot = a[None] + along[..., None] * u[None]
        gap = np.hypot(*(xy[:, None, :] - foot).transpose(2, 0, 1))
        segment = np.argmin(gap, axis=1)
        rows = np.arange(len(xy))
        side = rel[rows, segment, 1] * u[segment, 0] - rel[rows, segment, 0] * u[segment, 1]
        return start[segment] + along[rows, segment], np.where(side >= 0, 1.0, -1.0) * gap[rows, segment], segment

    def from_axis(self, s: np.ndarray, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Canonical points at arc length s and offset t, and the tangent angle there."""
        a, d, seg, start, na, nb = self._frames()
        segment = np.clip(np.searchsorted(start, s, side="right") - 1, 0, len(seg) - 1)
        lam = (s - start[segment]) / seg[segment]
        m = na[segment] + lam[:, None] * (nb - na)[segment]
        xy = a[segment] + lam[:, None] * d[segment] + t[:, None] * m
        return xy, np.arctan2(d[segment, 1], d[segment, 0])


def _chords(rings: List[np.ndarray], xs: np.ndarray) -> List[np.ndarray]:
    """For each x of ``xs``, the inside intervals [(y0, y1), ...] of the vertical line at x (even-odd rule
    over all rings), every line at once."""
    p = np.concatenate(rings)
    q = np.concatenate([np.roll(ring, -1, axis=0) for ring in rings])
    x = xs[:, None]
    cross = (p[None, :, 0] <= x) != (q[None, :, 0] <= x)                       # (samples, edges)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = p[None, :, 1] + (x - p[None, :, 0]) * (q[None, :, 1] - p[None, :, 1]) / (q[None, :, 0] - p[None, :, 0])
    y = np.sort(np.where(cross, y, np.inf), axis=1)
    counts = cross.sum(axis=1) // 2 * 2
    return [row[:k].reshape(-1, 2) for row, k in zip(y, counts)]


def medial_axis(block: Polygon, length: float, width: float, samples: int = 16,
                straight_fill: float = 0.9) -> Axis:
    """The axis of a block given in its canonical frame; ``length``/``width`` are its rectangle sides."""
    half = length / 2.0
    if block.area >= straight_fill * length * width or samples < 2:
        return Axis(np.array([[-half, 0.0], [half, 0.0]]), width)
    rings = [np.asarray(block.exterior.coords)[:-1, :2]] + [np.asarray(r.coords)[:-1, :2] for r in block.interiors]
    xs = -half + (np.arange(samples) + 0.5) * length / samples
    mids, lengths, previous = [], [], None
    for x, chords in zip(xs, _chords(rings, xs)):
        if len(chords) == 0:
            continue
        centre = 0.5 * (chords[:, 0] + chords[:, 1])        # their midpoints (the mean of the two, exactly)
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
