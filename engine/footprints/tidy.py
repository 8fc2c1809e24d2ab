"""Tidying generated footprints: every building inside its block, no two overlapping.

The decoder places buildings from continuous predictions, so some cross the block's edge (onto the road) or
overlap a neighbour. A planner cannot use such a layout, so ``complete_city`` tidies each generated block by
default: a footprint that leaves the block is moved inside it whole where a short translation does it (at
most its own size: ``shifts_inside``) and cut to it otherwise, then footprints are taken from the largest
down and each gives up what overlaps the ones already placed. A footprint is kept (as its largest
remaining part) only while it keeps ``keep_share`` of its area and at least ``MIN_AREA_M2``; otherwise it
is dropped. What GEOS cut loses its needles (``despiked``: where two outlines nearly share an edge, the cut
can run out along it and back). The raw decoder output stays available (``tidy=False``, ``generate
--raw``); docs/gmae.md reports both.

Coordinates are tested with numpy first (all vertices inside a convex block; all inside or all outside a
concave one with its boundary out of the footprint's reach; bounding boxes apart, or an edge normal that
separates two outlines), so GEOS only works on the footprints that need it, and a shapely object is made
only for those: the others stay WKB written from their coordinates.
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import numpy as np
from shapely.errors import TopologicalError
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union
from shapely.prepared import prep
from shapely import vectorized

from ..common.polygon_store import PolygonStore, polygon_wkb_rings
from .codec import DecodedRings

KEEP_SHARE = 0.5
CONVEX = 1.0 - 1e-9      # s_i's area / convex hull area above this: the block is its own hull
MIN_AREA_M2 = 4.0
INSIDE_MARGIN = 0.05     # m: how far past the block's edge a footprint moved inside goes
SPIKE_COS = -0.999       # a ring that turns by more than 177.4 degrees at a vertex has a spike there
SPIKE_AREA = 0.01        # removing a footprint's spikes may change its area by at most this share


def largest_polygon(geometry) -> Polygon:
    """The largest polygon of a geometry (empty Polygon if it has none)."""
    if isinstance(geometry, Polygon):
        return geometry
    parts = [g for g in getattr(geometry, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    polygons = [p for g in parts for p in (g.geoms if isinstance(g, MultiPolygon) else [g])]
    return max(polygons, key=lambda p: p.area) if polygons else Polygon()


def packed(rings: Sequence[np.ndarray]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rings ((vertices, 2) each) as one (N, 2) array, with each ring's vertex count and first row."""
    counts = np.array([len(r) for r in rings])
    return np.concatenate(rings), counts, np.concatenate([[0], np.cumsum(counts)[:-1]])


def shoelace_areas(rings: Sequence[np.ndarray]) -> np.ndarray:
    """The area of each ring ((vertices, 2), closed or not), all at once: the shoelace formula on
    coordinates relative to the ring's first vertex, as GEOS computes it (products of world coordinates of
    1e6 m would lose their last millimetres)."""
    if len(rings) == 0:
        return np.zeros(0)
    xy, counts, starts = packed(rings)
    k = np.arange(len(xy))
    first = np.repeat(starts, counts)
    last = first + np.repeat(counts, counts) - 1
    after, before = np.where(k == last, first, k + 1), np.where(k == first, last, k - 1)
    terms = (xy[:, 0] - xy[first, 0]) * (xy[after, 1] - xy[before, 1])
    return 0.5 * np.abs(np.add.reduceat(terms, starts))


def ring_areas(rings: DecodedRings) -> np.ndarray:
    """The area of each decoded footprint: its outline less its holes."""
    areas = shoelace_areas(rings.outers)
    for j, holes in rings.holes.items():
        areas[j] -= shoelace_areas(holes).sum()
    return areas


def distinct_packed(xy: np.ndarray, counts: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Open rings packed one after the other ((N, 2), ``counts`` vertices each) without the vertices that
    repeat the one before them (GEOS leaves some in what it cuts), and the rings' new vertex counts."""
    ring = np.repeat(np.arange(len(counts)), counts)
    k, start = np.arange(len(xy)), np.repeat(np.cumsum(counts) - counts, counts)
    before = np.where(k == start, start + np.repeat(counts, counts) - 1, k - 1)
    distinct = np.hypot(*(xy - xy[before]).T) > 1e-9
    return xy[distinct], np.bincount(ring[distinct], minlength=len(counts))


def packed_spike_tips(xy: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """For open rings packed one after the other (``distinct_packed``'s), whether each vertex is the tip of
    a spike: the ring turns back on itself there (the edges before and after it within ``SPIKE_COS`` of
    opposite directions). Rings of fewer than 3 vertices have none."""
    k, start = np.arange(len(xy)), np.repeat(np.cumsum(counts) - counts, counts)
    end = start + np.repeat(counts, counts) - 1
    into = xy - xy[np.where(k == start, end, k - 1)]
    out = xy[np.where(k == end, start, k + 1)] - xy
    return ((into * out).sum(1) < SPIKE_COS * np.hypot(*into.T) * np.hypot(*out.T)) & (np.repeat(counts, counts) > 2)


def distinct_vertices(ring: np.ndarray) -> np.ndarray:
    """A closed ring ((n, 2), first vertex repeated last) without repeated vertices (``distinct_packed``)."""
    kept, _ = distinct_packed(ring[:-1], np.array([len(ring) - 1]))
    return np.vstack([kept, kept[:1]]) if len(kept) else ring


def spike_tips(ring: np.ndarray) -> np.ndarray:
    """For a closed ring without repeated vertices, whether each vertex but the last is a spike's tip."""
    return packed_spike_tips(ring[:-1], np.array([len(ring) - 1]))


def spiked(rings: Sequence[Sequence[np.ndarray]]) -> np.ndarray:
    """For each polygon, given as its closed rings ((vertices, 2) each), whether any ring has a spike tip,
    every ring of every polygon tested at once."""
    owner = np.repeat(np.arange(len(rings)), [len(r) for r in rings])
    flat = [ring[:-1] for polygon in rings for ring in polygon]
    if not flat:
        return np.zeros(len(rings), dtype=bool)
    xy, counts, _ = packed(flat)
    xy, counts = distinct_packed(xy, counts)
    tips = packed_spike_tips(xy, counts)
    return np.bincount(owner[np.repeat(np.arange(len(flat)), counts)[tips]], minlength=len(rings)) > 0


def despiked(shape: Polygon) -> Polygon:
    """``shape`` without spikes: GEOS cuts footprints whose edges nearly meet into rings that run out along
    an edge and back (next to no area, a needle metres long on the map). Tip vertices are removed until
    none is left; ``shape`` itself if it has none, or if what is left is not a valid polygon with at most
    its area and at least ``1 - SPIKE_AREA`` of it (a needle into the footprint stays: filling it would
    add area that a neighbour may hold)."""
    if shape.is_empty:
        return shape
    rings = [distinct_vertices(np.asarray(r.coords)[:, :2]) for r in [shape.exterior, *shape.interiors]]
    if not any(spike_tips(r).any() for r in rings if len(r) > 3):
        return shape
    cleaned = []
    for ring in rings:
        for _ in range(len(ring)):
            tips = spike_tips(ring) if len(ring) > 3 else np.zeros(0, dtype=bool)
            if not tips.any():
                break
            kept = ring[:-1][~tips]
            ring = distinct_vertices(np.vstack([kept, kept[:1]]))
        cleaned.append(ring)
    if len(cleaned[0]) < 4:
        return shape
    result = Polygon(cleaned[0], [r for r in cleaned[1:] if len(r) >= 4])
    if not result.is_valid or not (1.0 - SPIKE_AREA) * shape.area <= result.area <= shape.area * (1.0 + 1e-9):
        return shape
    return result


def overlay(shape: Polygon, operation: str, other) -> BaseGeometry:
    """``shape.intersection(other)`` or ``.difference``; a footprint GEOS finds invalid is repaired
    (``buffer(0)``) and tried again. (Decoded templates of at least ``MIN_AREA_M2`` are valid polygons,
    and so is what GEOS cuts from them.)"""
    try:
        return getattr(shape, operation)(other)
    except TopologicalError:
        return getattr(shape.buffer(0), operation)(other)


def separated(outers: Sequence[np.ndarray], pairs: np.ndarray, tolerance: float = 1e-3) -> np.ndarray:
    """For each pair (i, j) of footprints, whether an edge normal of either outline separates their
    vertices by more than ``tolerance`` metres: then their convex hulls, and so the footprints and anything
    cut from them, cannot meet. (For two convex outlines this is the separating-axis test; ``False`` only
    means GEOS must decide.)"""
    if len(pairs) == 0:
        return np.zeros(0, dtype=bool)
    xy, counts, first = packed(outers)
    # (n, V, 2): every outline padded to the longest by repeating its last vertex
    padded = xy[first[:, None] + np.minimum(np.arange(counts.max()), counts[:, None] - 1)]
    edges = np.roll(padded, -1, axis=1) - padded
    normals = np.stack([-edges[..., 1], edges[..., 0]], -1)                                      # (n, V, 2)
    a, b = padded[pairs[:, 0]], padded[pairs[:, 1]]                                              # (P, V, 2)
    axes = np.concatenate([normals[pairs[:, 0]], normals[pairs[:, 1]]], 1)                      # (P, 2V, 2)
    project_a, project_b = np.einsum("pvc,pac->pav", a, axes), np.einsum("pvc,pac->pav", b, axes)
    gap = np.maximum(project_b.min(2) - project_a.max(2), project_a.min(2) - project_b.max(2))  # (P, 2V)
    return (gap > tolerance * np.hypot(axes[..., 0], axes[..., 1]) + 1e-12).any(1)


def boundary_segments(block: Polygon) -> Tuple[np.ndarray, np.ndarray]:
    """The block's boundary as segments: starts (m, 2) and their vectors (m, 2), every ring."""
    rings = [np.asarray(block.exterior.coords)] + [np.asarray(r.coords) for r in block.interiors]
    starts = np.concatenate([r[:-1, :2] for r in rings])
    return starts, np.concatenate([r[1:, :2] - r[:-1, :2] for r in rings])


def beyond_reach(rings: Sequence[np.ndarray], segments: Tuple[np.ndarray, np.ndarray],
                 margin: float = 1e-3) -> np.ndarray:
    """For each ring, whether the block's boundary stays out of its reach: no boundary segment comes within
    ``margin`` metres of the disc around the mean of its vertices through the farthest one. Such a ring lies
    on one side of the boundary: wholly inside the block if its vertices are, wholly outside if they are not."""
    if len(rings) == 0:
        return np.zeros(0, dtype=bool)
    starts, vectors = segments
    origin = starts[0]                          # coordinates near the block: products of 1e6 m lose digits
    xy, counts, first = packed([r - origin for r in rings])
    centres = np.add.reduceat(xy, first) / counts[:, None]
    radii = np.sqrt(np.maximum.reduceat(((xy - np.repeat(centres, counts, 0)) ** 2).sum(1), first))
    _, distance = nearest_on_segments(centres, (starts - origin, vectors))
    return distance.min(1) > radii + margin


def nearest_on_segments(points: np.ndarray, segments: Tuple[np.ndarray, np.ndarray]) -> Tuple[np.ndarray, np.ndarray]:
    """For each point (k, 2) and segment (starts, vectors: (m, 2) each), the segment's point nearest to it
    (k, m, 2) and their distance (k, m)."""
    starts, vectors = segments
    along = np.clip(((points[:, None, :] - starts[None]) * vectors[None]).sum(-1)
                    / np.maximum((vectors ** 2).sum(1), 1e-18), 0.0, 1.0)
    nearest = starts[None] + along[..., None] * vectors[None]
    return nearest, np.hypot(*(nearest - points[:, None, :]).transpose(2, 0, 1))


def shifts_inside(block, rings: Sequence[np.ndarray], limits: Sequence[float], tries: int = 3,
                  segments: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> List[Optional[np.ndarray]]:
    """For each ring, the translation (2,) that brings every vertex inside ``block``, found by moving the
    vertex farthest outside onto the nearest point of the block's boundary (and ``INSIDE_MARGIN`` past it)
    up to ``tries`` times; None if that takes more than the ring's limit in metres or does not succeed. All
    rings still moving are tested together, each as it would be alone. ``block`` may be prepared
    (``shapely.prepared.prep``), then ``segments`` (its ``boundary_segments``) must be given."""
    segments = boundary_segments(block) if segments is None else segments
    shifts = [np.zeros(2) for _ in rings]
    found: List[Optional[np.ndarray]] = [None] * len(rings)
    moving = list(range(len(rings)))
    for attempt in range(tries + 1):
        if not moving:
            break
        points = [rings[j] + shifts[j] for j in moving]
        xy = np.concatenate(points)
        outside = np.split(~vectorized.contains(block, xy[:, 0], xy[:, 1]),
                           np.cumsum([len(p) for p in points])[:-1])
        for j in [j for j, out in zip(moving, outside) if not out.any()]:
            found[j] = shifts[j]
        if attempt == tries:
            break
        leaving = [(j, p[out]) for j, p, out in zip(moving, points, outside) if out.any()]
        if not leaving:
            break
        counts = [len(q) for _, q in leaving]
        p = np.concatenate([q for _, q in leaving])                           # (k, 2) the vertices outside
        nearest, distance = nearest_on_segments(p, segments)                  # (k, m, 2), (k, m)
        closest = distance.argmin(1)
        gap = distance[np.arange(len(p)), closest]
        still = []
        for (j, _), begin, count in zip(leaving, np.cumsum([0] + counts[:-1]), counts):
            far = begin + int(np.argmax(gap[begin:begin + count]))          # the vertex farthest outside
            step = nearest[far, closest[far]] - p[far]
            shifts[j] = shifts[j] + step * (1.0 + INSIDE_MARGIN / max(np.hypot(*step), 1e-9))
            if np.hypot(*shifts[j]) <= limits[j]:
                still.append(j)
        moving = still
    return found


def tidy_block(block: Polygon, decoded: DecodedRings, convex: bool,
               keep_share: float = KEEP_SHARE) -> Tuple[PolygonStore, np.ndarray]:
    """The tidied footprints of one block and the indices (into ``decoded``) they come from. A footprint
    that needed no change is held as its WKB (made from the coordinates: no shapely object unless it is
    read). ``convex``: the block equals its convex hull, so vertices inside mean the whole footprint is
    inside."""
    n = len(decoded.outers)
    if n == 0:
        return PolygonStore(), np.zeros(0, dtype=int)
    cache: List = []

    def prepared_block():
        """The block prepared for repeated tests, once."""
        if not cache:
            cache.append(prep(block))
        return cache[0]

    edges: List = []

    def segments() -> Tuple[np.ndarray, np.ndarray]:
        """The block's ``boundary_segments``, once."""
        if not edges:
            edges.append(boundary_segments(block))
        return edges[0]

    xy, _, starts = packed(decoded.outers)
    vertex_inside = vectorized.contains(block, xy[:, 0], xy[:, 1])
    all_inside = np.logical_and.reduceat(vertex_inside, starts)
    none_inside = ~np.logical_or.reduceat(vertex_inside, starts)
    if not all_inside.all():                 # move footprints that leave the block inside where they fit
        outers, holes = list(decoded.outers), dict(decoded.holes)
        leaving = np.flatnonzero(~all_inside)
        shifts = shifts_inside(prepared_block(), [outers[j] for j in leaving],
                               [float(np.ptp(outers[j], axis=0).max()) for j in leaving],
                               segments=segments())
        for j, shift in zip(leaving, shifts):
            if shift is not None:
                outers[j] = outers[j] + shift
                if j in holes:
                    holes[j] = [hole + shift for hole in holes[j]]
                all_inside[j] = True
        decoded = DecodedRings(outers, holes, decoded.heights, decoded.live)
        xy, _, starts = packed(decoded.outers)
    bounds = np.column_stack([np.minimum.reduceat(xy[:, 0], starts), np.minimum.reduceat(xy[:, 1], starts),
                              np.maximum.reduceat(xy[:, 0], starts), np.maximum.reduceat(xy[:, 1], starts)])
    areas = ring_areas(decoded)
    shapes: List[Optional[Polygon]] = [None] * n       # made only for the footprints GEOS must work on

    def shape(j: int) -> Polygon:
        if shapes[j] is None:
            shapes[j] = Polygon(decoded.outers[j], decoded.holes.get(j, []))
        return shapes[j]

    inside = None if convex else prepared_block()
    # footprints GEOS need not test: every vertex outside the block (not moved inside) or, in a concave
    # block, every vertex inside, and the boundary out of reach: they lie wholly outside or wholly inside
    sided = (areas >= MIN_AREA_M2) & ((~all_inside & none_inside) | (all_inside & (inside is not None)))
    clear = np.zeros(n, dtype=bool)
    if sided.any():
        clear[sided] = beyond_reach([decoded.outers[j] for j in np.flatnonzero(sided)], segments())
    for j in range(n):
        if areas[j] < MIN_AREA_M2:                    # dropped below in any case
            continue
        if clear[j] and not all_inside[j]:            # wholly outside: its cut is empty
            shapes[j], bounds[j] = Polygon(), (0.0, 0.0, 0.0, 0.0)
            continue
        if not all_inside[j] or (inside is not None and not clear[j] and not inside.contains(shape(j))):
            shapes[j] = largest_polygon(overlay(shape(j), "intersection", block))
            bounds[j] = shapes[j].bounds if not shapes[j].is_empty else (0.0, 0.0, 0.0, 0.0)
    overlapping = ((bounds[:, None, 0] < bounds[None, :, 2]) & (bounds[:, None, 2] > bounds[None, :, 0]) &
                   (bounds[:, None, 1] < bounds[None, :, 3]) & (bounds[:, None, 3] > bounds[None, :, 1]))
    np.fill_diagonal(overlapping, False)
    pairs = np.argwhere(np.triu(overlapping))
    apart = pairs[separated(decoded.outers, pairs)]
    overlapping[apart[:, 0], apart[:, 1]] = overlapping[apart[:, 1], apart[:, 0]] = False
    kept: List[int] = []
    placed = np.zeros(n, dtype=bool)
    for i in np.argsort(-areas, kind="stable"):                 # largest first
        near = np.flatnonzero(overlapping[i] & placed)
        if shapes[i] is None and len(near) == 0:     # untouched and nothing placed near it
            if areas[i] >= MIN_AREA_M2:
                kept.append(int(i))
                placed[i] = True
            continue
        current = shape(i)
        if current.is_empty or current.area < max(keep_share * areas[i], MIN_AREA_M2):
            continue
        test = prep(current) if len(near) > 2 else current
        touching = [shape(j) for j in near if test.intersects(shape(j))]
        if touching:
            current = largest_polygon(overlay(current, "difference", unary_union(touching)))
            if current.is_empty or current.area < max(keep_share * areas[i], MIN_AREA_M2):
                continue
            shapes[i] = current
        kept.append(int(i))
        placed[i] = True
    order = np.array(sorted(kept), dtype=int)
    # what GEOS cut may hold needles: tested on its WKB, which the writer needs in any case
    made = {int(i): shapes[i].wkb for i in order if shapes[i] is not None}
    for i, needle in zip(list(made), spiked([polygon_wkb_rings(data) for data in made.values()])):
        if needle:
            made[i] = despiked(shapes[i]).wkb
    return PolygonStore(made.get(int(i)) or decoded.wkb(i) for i in order), order


def block_footprints(graph, block: int, rings: DecodedRings, tidy: bool = True) -> Tuple[PolygonStore, np.ndarray]:
    """The footprints of one decoded block of ``graph`` (a ``CityGraph``) as generation writes them, and the
    indices (into ``rings``) they come from: tidied (``tidy_block``), or the decoder's own with ``tidy`` off."""
    if not tidy:
        return PolygonStore(rings.wkb(j) for j in range(len(rings.outers))), np.arange(len(rings.outers))
    return tidy_block(graph.blocks[block], rings, convex=graph.features[block, 2] > CONVEX)
