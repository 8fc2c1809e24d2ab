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

import os
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import ogr, osr
from scipy.optimize import linear_sum_assignment
from scipy.stats import wasserstein_distance
from shapely import wkb
from shapely.errors import ShapelyError

from ..common.errors import InputError
from ..common.geometry import exterior_rings, hull_rect, min_area_rects
from ..common.polygon_store import wkb_at
from ..generation.schema import variant_layers
from ..graph.citygraph import CityGraph
from ..reading.crs import describe
from ..reading.ogr_columns import refuse_text_in_numbers
from ..reading.ogr_layers import wkb_is_finite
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


#: the fields a layout written by ``generate`` has in each of its layers
LAYOUT_FIELDS = {"buildings": ("block_id", "height", "source"), "blocks": ("block_id", "generated")}


def layout_variants(data) -> int:
    """How many variants (``schema.variant_layers``) an open layout file holds."""
    count = 0
    while data.GetLayerByName(variant_layers(count + 1)[0]) is not None:
        count += 1
    return count


def read_layout_file(path: str, city: Optional[CityGraph] = None, variant: Optional[int] = None):
    """Buildings (geometry, block_id, height, source) and the generated flag per block of a ``generate``
    output; with ``city``, refused unless it is a layout of that city: the same CRS and the same blocks
    (ids and geometries, ``check_layout_blocks``). A file that is not such a layout (a city graph file, say),
    a NULL geometry or block id, or a coordinate that is not a finite number is an InputError. ``variant``:
    which of the file's variants (1, 2, ...); a file of several variants is refused without one."""
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    try:
        data = ogr.Open(path)
    except RuntimeError as err:
        raise InputError(f"{path}: not a GeoPackage GDAL can read ({err})") from err
    if data is None or data.GetLayerByName("buildings") is None or data.GetLayerByName("blocks") is None:
        raise InputError(f"{path}: not a layout written by 'generate' (needs layers buildings and blocks)")
    variants = layout_variants(data)
    if variant is None and variants > 1:
        raise InputError(f"{path}: the layout holds {variants} variants: choose one (--variant 1 to {variants})")
    if variant is not None and not 1 <= variant <= variants:
        raise InputError(f"{path}: no variant {variant}: the layout holds {variants} (1 to {variants})")
    names = dict(zip(("buildings", "blocks"), variant_layers(variant or 1)))
    if data.GetLayerByName(names["blocks"]) is None:
        raise InputError(f"{path}: variant {variant} has no layer {names['blocks']}")
    for name, fields in LAYOUT_FIELDS.items():
        refuse_text_in_numbers(data, data.GetLayerByName(names[name]), path, "give a layout written by 'generate'")
        definition = data.GetLayerByName(names[name]).GetLayerDefn()
        missing = [f for f in fields if definition.GetFieldIndex(f) < 0]
        if missing:
            hint = " (it is a city graph file: give the output of 'generate')" \
                if data.GetLayerByName("block_edges") is not None else ""
            raise InputError(f"{path}: not a layout written by 'generate': layer {name!r} has no field "
                             f"{', '.join(map(repr, missing))}{hint}")
    try:
        buildings = []
        for f in data.GetLayerByName(names["buildings"]):
            geometry, block = f.GetGeometryRef(), f.GetField("block_id")
            if geometry is None or block is None:
                raise InputError(f"{path}: building {f.GetFID()} of the layout has no "
                                 f"{'geometry' if geometry is None else 'block_id'}")
            data_wkb = bytes(geometry.ExportToWkb(ogr.wkbNDR))
            if not wkb_is_finite(data_wkb):
                raise InputError(f"{path}: building {f.GetFID()} of the layout has a coordinate that is not a "
                                 f"finite number")
            height = f.GetField("height")
            if height is not None and not abs(float(height)) <= 1000.0:     # inf, or absurd; NaN is read as NULL
                raise InputError(f"{path}: building {f.GetFID()} of the layout has a height of {height} m, not a "
                                 "building's")
            buildings.append((wkb.loads(data_wkb), int(block), np.nan if height is None else float(height),
                              f.GetField("source")))
        generated, shapes = {}, {}
        for f in data.GetLayerByName(names["blocks"]):
            block = f.GetField("block_id")
            if block is None:
                raise InputError(f"{path}: block {f.GetFID()} of the layout has no block_id")
            generated[int(block)] = bool(f.GetField("generated"))
            geometry = f.GetGeometryRef()
            shapes[int(block)] = None if geometry is None else bytes(geometry.ExportToWkb(ogr.wkbNDR))
        srs = data.GetLayerByName(names["blocks"]).GetSpatialRef()
    except (RuntimeError, ShapelyError, ValueError, TypeError) as err:
        if isinstance(err, InputError):
            raise
        raise InputError(f"{path}: the layout cannot be read ({type(err).__name__}: {err})") from err
    if city is not None:
        check_layout_blocks(path, city, srs, shapes)
    return buildings, generated


def check_layout_blocks(path: str, city: CityGraph, srs: Optional[osr.SpatialReference],
                        shapes: Dict[int, Optional[bytes]], tolerance_m: float = 1e-3) -> None:
    """Refuse a layout that is not of ``city``: its CRS another, or its blocks not the city's blocks (every
    block id 0 .. n - 1 once, each geometry the city's to ``tolerance_m``); a layout of another city
    (or of this city prepared again with other options) would be scored against the wrong blocks."""
    from ..reading.crs import srs_from_user
    name = city.name or "the city"
    if srs is None:
        raise InputError(f"{path}: the layout's blocks have no CRS; it cannot be a layout of {name}")
    city_srs = srs_from_user(city.crs)
    if not srs.IsSame(city_srs):
        raise InputError(f"{path}: the layout is in another CRS ({describe(srs)}) than {name} "
                         f"({describe(city_srs)}): not a layout of this city")
    if sorted(shapes) != list(range(city.n_blocks)):
        raise InputError(f"{path}: the layout's {len(shapes)} blocks are not the {city.n_blocks} blocks of {name} "
                         f"(block ids 0 to {city.n_blocks - 1}): a layout of another city, or of another "
                         f"preparation of it")
    for b in range(city.n_blocks):
        mine, theirs = shapes[b], wkb_at(city.blocks, b)
        if mine == theirs:
            continue
        if mine is None or not wkb_is_finite(mine) or not _same_polygon(wkb.loads(mine), city.blocks[b], tolerance_m):
            raise InputError(f"{path}: block {b} of the layout is not block {b} of {name}: a layout of another "
                             f"city, or of another preparation of it")


def _same_polygon(a, b, tolerance_m: float) -> bool:
    """The same polygon to ``tolerance_m``: bounds within it and the areas within it times the perimeter."""
    return bool(np.allclose(a.bounds, b.bounds, rtol=0.0, atol=tolerance_m)
                and abs(a.area - b.area) <= tolerance_m * max(a.length, b.length))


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
