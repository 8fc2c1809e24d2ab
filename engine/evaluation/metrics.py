"""Stage 9: the reconstruction metrics of the paper's Tab. 2 (definitions in docs/metrics.md).

All six compare, block by block, a real layout with a reconstructed one whose buildings correspond to the
real ones (``matches``: pairs of real and reconstructed indices, e.g. by slot):

* ``overlap_pct``: building-building overlap of the reconstruction, 100 * sum(sum of areas - area of
  union) / sum(sum of areas);
* ``out_block_pct``: 100 * sum(area of the union outside the block) / sum(area of the union);
* ``pos_err_pct``: mean over matched buildings of the centroid distance over the block's diagonal, x 100;
* ``geom_err_pct``: mean over matched buildings of mean(|d length|, |d width|, |d height|) over the
  block's long side, x 100 (length, width of the minimum-area rectangle; height only where known);
* ``count_err_pct``: 100 * sum |n_rec - n_real| / sum n_real;
* ``coverage_err_pct``: 100 * sum |built area in block, rec - real| / sum real built area in block.

``real_overlap_pct`` and ``real_out_block_pct`` are the same two quality figures of the real layouts, the
floor a reconstruction is compared with.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Sequence

import numpy as np
from shapely.geometry import Polygon
from shapely.ops import unary_union

from ..common.geometry import areas_centroids, exterior_rings, hull_rect, min_area_rects

METRIC_KEYS = ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct")


def _union_areas(footprints: Sequence[Polygon], block: Polygon) -> tuple:
    """(sum of areas, area of union, area of union inside the block)."""
    if not footprints:
        return 0.0, 0.0, 0.0
    union = unary_union([f if f.is_valid else f.buffer(0) for f in footprints])
    return float(sum(f.area for f in footprints)), union.area, union.intersection(block).area


@dataclass
class ReconstructionMetrics:
    """Accumulates the sums behind the six metrics over blocks."""

    area_sum: float = 0.0
    overlap_area: float = 0.0
    union_area: float = 0.0
    outside_area: float = 0.0
    pos_err: List[float] = field(default_factory=list)
    geom_err: List[float] = field(default_factory=list)
    count_real: int = 0
    count_abs_err: int = 0
    cover_real: float = 0.0
    cover_abs_err: float = 0.0
    n_blocks: int = 0
    real_area_sum: float = 0.0
    real_overlap_area: float = 0.0
    real_union_area: float = 0.0
    real_outside_area: float = 0.0

    def add_block(self, block: Polygon, real: Sequence[Polygon], real_heights: np.ndarray,
                  rec: Sequence[Polygon], rec_heights: np.ndarray, matches: np.ndarray) -> None:
        rect = hull_rect(block)
        self.n_blocks += 1
        self.count_real += len(real)
        self.count_abs_err += abs(len(rec) - len(real))
        total, union, inside = _union_areas(rec, block)
        self.area_sum += total
        self.overlap_area += total - union
        self.union_area += union
        self.outside_area += union - inside
        real_total, real_union, real_inside = _union_areas(real, block)
        self.real_area_sum += real_total
        self.real_overlap_area += real_total - real_union
        self.real_union_area += real_union
        self.real_outside_area += real_union - real_inside
        self.cover_real += real_inside
        self.cover_abs_err += abs(inside - real_inside)
        if len(matches) == 0:
            return
        ri, ci = matches[:, 0], matches[:, 1]
        real_sel, rec_sel = [real[i] for i in ri], [rec[j] for j in ci]
        real_c = areas_centroids(exterior_rings(real_sel))[:, 1:]
        rec_c = areas_centroids(exterior_rings(rec_sel))[:, 1:]
        self.pos_err.extend((100.0 * np.hypot(*(real_c - rec_c).T) / max(rect.diagonal, 1e-9)).tolist())
        real_r, rec_r = min_area_rects(exterior_rings(real_sel)), min_area_rects(exterior_rings(rec_sel))
        dl, dw = np.abs(real_r[:, 3] - rec_r[:, 3]), np.abs(real_r[:, 4] - rec_r[:, 4])
        dh = np.abs(np.asarray(real_heights, float)[ri] - np.asarray(rec_heights, float)[ci])
        known = np.isfinite(dh)
        mean = np.where(known, (dl + dw + np.where(known, dh, 0.0)) / 3.0, (dl + dw) / 2.0)
        self.geom_err.extend((100.0 * mean / max(rect.length, 1e-9)).tolist())

    def sums(self) -> np.ndarray:
        """The sums the six metrics are ratios of, in ``metric_values``' order (sums of several blocks add)."""
        return np.array([self.overlap_area, self.area_sum, self.outside_area, self.union_area,
                         float(np.sum(self.pos_err)), len(self.pos_err), float(np.sum(self.geom_err)),
                         len(self.geom_err), self.count_abs_err, self.count_real, self.cover_abs_err,
                         self.cover_real], dtype=float)

    def result(self) -> Dict[str, float]:
        def ratio(a: float, b: float) -> float:
            return max(0.0, 100.0 * a / b) if b > 0 else 0.0   # sums of areas can round below zero
        return {
            "overlap_pct": ratio(self.overlap_area, self.area_sum),
            "out_block_pct": ratio(self.outside_area, self.union_area),
            "pos_err_pct": float(np.mean(self.pos_err)) if self.pos_err else 0.0,
            "geom_err_pct": float(np.mean(self.geom_err)) if self.geom_err else 0.0,
            "count_err_pct": ratio(self.count_abs_err, self.count_real),
            "coverage_err_pct": ratio(self.cover_abs_err, self.cover_real),
            "n_blocks": self.n_blocks,
            "real_overlap_pct": ratio(self.real_overlap_area, self.real_area_sum),
            "real_out_block_pct": ratio(self.real_outside_area, self.real_union_area),
        }


def metric_values(sums: np.ndarray) -> np.ndarray:
    """(..., 6) the metrics of ``METRIC_KEYS`` from (..., 12) ``ReconstructionMetrics.sums`` (e.g. of bootstrap
    resamples of split cells), with the same conventions as ``result``."""
    numerators, denominators = sums[..., 0::2], sums[..., 1::2]
    values = np.divide(numerators, denominators, out=np.zeros_like(numerators), where=denominators > 0)
    return np.maximum(values * 100.0 / np.array([1, 1, 100, 100, 1, 1]), 0.0)
