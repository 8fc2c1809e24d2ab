"""Generation metrics of the paper's Tab. 1: LayoutSim, CT, CTS, WD-5D, WD-CO, Overlap, Out-Blk.

Definitions (docs/metrics.md): a block's layout is its buildings in the block's canonical frame (its minimum
rotated rectangle, long side on x) in block units: centre (x / L, y / W), size (l / L, w / W) of each
footprint's minimum-area rectangle, height.

* ``layout_sim(A, B)`` in [0, 1]: buildings matched by the Hungarian method on
  d = |centre difference| + |dl| + |dw|; each match scores sqrt(min(a_i, a_j)) * 2^-(|dc| + 2 (|dl| + |dw|))
  (READ's DocSim form), the sum over matches divided by sum(sqrt(a)) of the layout with more area: identical
  layouts score 1, two empty blocks 1, an empty and a built block 0.
* ``CT`` of a set of blocks: the mean over the blocks of the mean LayoutSim with their graph neighbours whose
  real building data is known (the same neighbours in both cities; priors count with their buildings).
  ``CTS = CT_gen - CT_real`` on the same blocks (> 0 over-similar, < 0 over-diverse).
* ``WD-5D``: the mean of the 1-D Wasserstein distances between generated and real buildings of the scored
  blocks in x, y, l, w (block units) and height / 10 m. ``WD-CO``: the 1-D Wasserstein distance between their
  building counts per block.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np
from osgeo import ogr
from scipy.optimize import linear_sum_assignment
from scipy.stats import wasserstein_distance
from shapely import wkb

from .citygraph import CityGraph
from .errors import InputError
from .geometry import exterior_rings, hull_rect, min_area_rects
from .metrics import ReconstructionMetrics


@dataclass
class BlockLayout:
    """(n, 5) x, y, l, w in block units and height (m, NaN unknown)."""

    values: np.ndarray

    @property
    def areas(self) -> np.ndarray:
        return self.values[:, 2] * self.values[:, 3]


def block_layout(block, footprints: Sequence, heights: np.ndarray) -> BlockLayout:
    if len(footprints) == 0:
        return BlockLayout(np.zeros((0, 5)))
    frame = hull_rect(block)
    rects = min_area_rects(exterior_rings(list(footprints)))
    c, s = np.cos(frame.angle), np.sin(frame.angle)
    d = rects[:, :2] - np.array([frame.cx, frame.cy])
    x, y = (d[:, 0] * c + d[:, 1] * s) / max(frame.length, 1e-9), (-d[:, 0] * s + d[:, 1] * c) / max(frame.width, 1e-9)
    across = np.abs(np.sin(rects[:, 2] - frame.angle)) > np.sqrt(0.5)   # long side across the block
    l = np.where(across, rects[:, 4], rects[:, 3]) / max(frame.length, 1e-9)
    w = np.where(across, rects[:, 3], rects[:, 4]) / max(frame.width, 1e-9)
    return BlockLayout(np.column_stack([x, y, l, w, np.asarray(heights, float)]))


def layout_sim(a: BlockLayout, b: BlockLayout) -> float:
    if len(a.values) == 0 and len(b.values) == 0:
        return 1.0
    if len(a.values) == 0 or len(b.values) == 0:
        return 0.0
    va, vb = a.values, b.values
    dc = np.hypot(va[:, None, 0] - vb[None, :, 0], va[:, None, 1] - vb[None, :, 1])
    ds = np.abs(va[:, None, 2] - vb[None, :, 2]) + np.abs(va[:, None, 3] - vb[None, :, 3])
    rows, cols = linear_sum_assignment(dc + ds)
    weight = np.sqrt(np.minimum(a.areas[rows], b.areas[cols]))
    score = (weight * 2.0 ** -(dc[rows, cols] + 2.0 * ds[rows, cols])).sum()
    norm = max(np.sqrt(a.areas).sum(), np.sqrt(b.areas).sum())
    return float(score / norm) if norm > 0 else 1.0


def block_contexts(layouts: Dict[int, BlockLayout], scored: Sequence[int], edges: np.ndarray) -> np.ndarray:
    """Each scored block's mean LayoutSim with its neighbours that have a layout (NaN where none has)."""
    neighbours: Dict[int, List[int]] = {}
    for i, j in edges:
        neighbours.setdefault(int(i), []).append(int(j))
        neighbours.setdefault(int(j), []).append(int(i))
    values = np.full(len(scored), np.nan)
    for k, i in enumerate(scored):
        around = [j for j in neighbours.get(int(i), []) if j in layouts]
        if around:
            values[k] = np.mean([layout_sim(layouts[int(i)], layouts[j]) for j in around])
    return values


def context(layouts: Dict[int, BlockLayout], scored: Sequence[int], edges: np.ndarray) -> float:
    """CT: mean over scored blocks of their mean LayoutSim with neighbours that have a layout."""
    values = block_contexts(layouts, scored, edges)
    return float(np.nanmean(values)) if np.isfinite(values).any() else 0.0


def read_layout_file(path: str):
    """Buildings (geometry, block_id, height, source) and the generated flag per block of a ``generate`` output."""
    try:
        data = ogr.Open(path)
    except RuntimeError as err:
        raise InputError(f"{path}: not a GeoPackage GDAL can read ({err})") from err
    if data is None or data.GetLayerByName("buildings") is None or data.GetLayerByName("blocks") is None:
        raise InputError(f"{path}: not a layout written by 'generate' (needs layers buildings and blocks)")
    buildings = [(wkb.loads(bytes(f.GetGeometryRef().ExportToWkb())), f.GetField("block_id"),
                  f.GetField("height") if f.GetField("height") is not None else np.nan, f.GetField("source"))
                 for f in data.GetLayerByName("buildings")]
    generated = {f.GetField("block_id"): bool(f.GetField("generated")) for f in data.GetLayerByName("blocks")}
    return buildings, generated


#: WD-5D's units: x, y, l, w in block units, height in tens of metres
WD_SCALE = np.array([1.0, 1.0, 1.0, 1.0, 10.0])


def wd_5d(real: Sequence[BlockLayout], generated: Sequence[BlockLayout]) -> float:
    """The mean over x, y, l, w and height / 10 m of the 1-D Wasserstein distances between the buildings of
    the real and of the generated layouts (unknown heights left out; NaN if a side has no building)."""
    real_v = np.concatenate([r.values for r in real] + [np.zeros((0, 5))])
    gen_v = np.concatenate([g.values for g in generated] + [np.zeros((0, 5))])
    distances = []
    for k in range(5):
        r, g = real_v[:, k] / WD_SCALE[k], gen_v[:, k] / WD_SCALE[k]
        r, g = r[np.isfinite(r)], g[np.isfinite(g)]
        if len(r) and len(g):
            distances.append(wasserstein_distance(r, g))
    return float(np.mean(distances)) if distances else float("nan")


def buildings_by_block(buildings) -> Dict[int, list]:
    """(geometry, height) of each block's buildings, from (geometry, block, height[, source]) rows."""
    by_block: Dict[int, list] = {}
    for geometry, block, height, *_ in buildings:
        by_block.setdefault(int(block), []).append((geometry, height))
    return by_block


def known_layouts(real: CityGraph, by_block: Dict[int, list]) -> Tuple[Dict[int, BlockLayout], Dict[int, BlockLayout]]:
    """The real and the given (``buildings_by_block``) layouts of every block known in ``real``: both cities'
    contexts over the same blocks."""
    real_layouts, layouts = {}, {}
    for b in np.flatnonzero(real.known):
        members = real.buildings_of(b)
        real_layouts[b] = block_layout(real.blocks[b], [real.buildings[i] for i in members], real.heights[members])
        items = by_block.get(int(b), [])
        layouts[b] = block_layout(real.blocks[b], [g for g, _ in items], np.array([h for _, h in items]))
    return real_layouts, layouts


def evaluate_layout(real: CityGraph, buildings, generated: Dict[int, bool]) -> Dict[str, float]:
    scored = [b for b, g in generated.items() if g and 0 <= b < real.n_blocks and real.known[b]]
    if not scored:
        raise InputError("no generated block is known in the real city: nothing to score")
    by_block = buildings_by_block(buildings)
    real_layouts, gen_layouts = known_layouts(real, by_block)
    metrics = ReconstructionMetrics()
    for b in scored:
        items = by_block.get(b, [])
        members = real.buildings_of(b)
        metrics.add_block(real.blocks[b], [real.buildings[i] for i in members], real.heights[members],
                          [g for g, _ in items], np.array([h for _, h in items]), np.zeros((0, 2), int))
    ct_real = context(real_layouts, scored, real.edges)
    ct_gen = context(gen_layouts, scored, real.edges)
    quality = metrics.result()
    counts_real = [len(real_layouts[b].values) for b in scored]
    counts_gen = [len(gen_layouts[b].values) if b in gen_layouts else 0 for b in scored]
    return {"cts": ct_gen - ct_real, "ct_real": ct_real, "ct_gen": ct_gen,
            "wd_5d": wd_5d([real_layouts[b] for b in scored], [gen_layouts[b] for b in scored]),
            "wd_co": float(wasserstein_distance(counts_real, counts_gen)),
            "overlap_pct": quality["overlap_pct"], "out_block_pct": quality["out_block_pct"],
            "n_blocks_scored": len(scored)}
