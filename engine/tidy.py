"""Tidying generated footprints: every building inside its block, no two overlapping.

The decoder places buildings from continuous predictions, so some cross the block's edge (onto the road) or
overlap a neighbour. A planner cannot use such a layout, so ``complete_city`` tidies each generated block by
default: a footprint that leaves the block is cut to it, then footprints are taken from the largest down and
each gives up what overlaps the ones already placed. A footprint is kept (as its largest remaining part)
only while it keeps ``keep_share`` of its area and at least ``MIN_AREA_M2``; otherwise it is dropped. The raw
decoder output stays available (``tidy=False``, ``generate --raw``); docs/gmae.md reports both.

Coordinates are tested with numpy first (all vertices inside a convex block, bounding boxes apart), so GEOS
only works on the few footprints that need it.
"""

from __future__ import annotations

from typing import List, Tuple

import numpy as np
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union
from shapely.prepared import prep
from shapely import vectorized

from .codec import DecodedRings

KEEP_SHARE = 0.5
CONVEX = 1.0 - 1e-9      # s_i's area / convex hull area above this: the block is its own hull
MIN_AREA_M2 = 4.0


def largest_polygon(geometry) -> Polygon:
    """The largest polygon of a geometry (empty Polygon if it has none)."""
    if isinstance(geometry, Polygon):
        return geometry
    parts = [g for g in getattr(geometry, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    polygons = [p for g in parts for p in (g.geoms if isinstance(g, MultiPolygon) else [g])]
    return max(polygons, key=lambda p: p.area) if polygons else Polygon()


def tidy_block(block: Polygon, decoded: DecodedRings, convex: bool,
               keep_share: float = KEEP_SHARE) -> Tuple[List[Polygon], np.ndarray]:
    """The tidied footprints of one block and the indices (into ``decoded``) they come from. ``convex``:
    the block equals its convex hull, so vertices inside mean the whole footprint is inside."""
    n = len(decoded.outers)
    if n == 0:
        return [], np.zeros(0, dtype=int)
    counts = np.array([len(o) for o in decoded.outers])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    xy = np.concatenate(decoded.outers)
    vertex_inside = vectorized.contains(block, xy[:, 0], xy[:, 1])
    all_inside = np.logical_and.reduceat(vertex_inside, starts)
    bounds = np.column_stack([np.minimum.reduceat(xy[:, 0], starts), np.minimum.reduceat(xy[:, 1], starts),
                              np.maximum.reduceat(xy[:, 0], starts), np.maximum.reduceat(xy[:, 1], starts)])
    shapes = decoded.polygons()
    areas = np.array([s.area for s in shapes])
    inside = None if convex else prep(block)
    for j in range(n):
        if not all_inside[j] or (inside is not None and not inside.contains(shapes[j])):
            shapes[j] = largest_polygon(shapes[j].buffer(0).intersection(block))
            bounds[j] = shapes[j].bounds if not shapes[j].is_empty else (0.0, 0.0, 0.0, 0.0)
    overlapping = ((bounds[:, None, 0] < bounds[None, :, 2]) & (bounds[:, None, 2] > bounds[None, :, 0]) &
                   (bounds[:, None, 1] < bounds[None, :, 3]) & (bounds[:, None, 3] > bounds[None, :, 1]))
    np.fill_diagonal(overlapping, False)
    kept: List[int] = []
    placed = np.zeros(n, dtype=bool)
    for i in np.argsort(-areas, kind="stable"):
        shape = shapes[i]
        if shape.is_empty or shape.area < max(keep_share * areas[i], MIN_AREA_M2):
            continue
        near = np.flatnonzero(overlapping[i] & placed)
        test = prep(shape) if len(near) > 2 else shape
        touching = [shapes[j] for j in near if test.intersects(shapes[j])]
        if touching:
            shape = largest_polygon(shape.buffer(0).difference(unary_union(touching)))
            if shape.is_empty or shape.area < max(keep_share * areas[i], MIN_AREA_M2):
                continue
            shapes[i] = shape
        kept.append(int(i))
        placed[i] = True
    order = np.array(sorted(kept), dtype=int)
    return [shapes[i] for i in order], order


def block_footprints(graph, block: int, rings: DecodedRings, tidy: bool = True) -> Tuple[List[Polygon], np.ndarray]:
    """The footprints of one decoded block of ``graph`` (a ``CityGraph``) as generation writes them, and the
    indices (into ``rings``) they come from: tidied (``tidy_block``), or the decoder's own with ``tidy`` off."""
    if not tidy:
        return rings.polygons(), np.arange(len(rings.outers))
    return tidy_block(graph.blocks[block], rings, convex=graph.features[block, 2] > CONVEX)
