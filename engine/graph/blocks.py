"""Stage 3: polygonise the road centrelines into faces and decide which faces are city blocks.

Thresholds (``BlockOptions``) follow the measured block statistics of our cities (data-stats.md):

* a face under ``min_area_m2`` (500 m2) is a traffic island or junction artefact: ``small``;
* a face over ``max_area_m2`` (2 km2) is a lake or rural interior, not a block: ``huge``;
* a face at least ``water_share`` (50 %) covered by water polygons is ``water``;
* a face whose minimum rotated rectangle is under ``sliver_width_m`` (15 m) wide or over
  ``sliver_aspect`` (10) long-to-wide is the median of a dual carriageway: ``sliver``, unless a building
  stands in it (then it is a narrow block, kept);
* every other face is a ``block``.

Before polygonising, a road end within ``snap_m`` (1 mm) of another road that does not pass exactly
through it is joined to that road (its point inserted into the nearest segment): a T-junction that misses by
a rounding error (about 1e-9 m once a layer went to EPSG:4326 and back) bounds its blocks as in the CRS the
network was drawn in, so a network gives the same blocks in any CRS.

Dangles (dead ends) and cut edges bound no face, so polygonising drops them by construction.

An extract cuts the network at its edge, leaving the outermost buildings in no face (5 % of Queens).
With ``close_boundary`` (default) the convex hull of the roads closes the network: the faces between the
outermost roads and the hull become blocks flagged ``at_edge`` (truncated by the data extent, usable as
context; training may leave them out).
"""

from __future__ import annotations

import ctypes
import struct
import warnings
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import shapely
from shapely import vectorized, wkb
from shapely.geometry import LineString, MultiLineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union
from shapely.strtree import STRtree

from ..common.errors import InputError
from ..common.geometry import exterior_rings, hull_rings, min_area_rects

SHAPELY_2 = shapely.__version__.startswith("2")
if not SHAPELY_2:
    from shapely.geometry.base import geom_factory
    from shapely.geos import lgeos

BLOCK, SMALL, HUGE, SLIVER, WATER = "block", "small", "huge", "sliver", "water"


#: the largest road-end snapping distance the tools and the command line accept (m)
MAX_SNAP_M = 10.0


@dataclass(frozen=True)
class BlockOptions:
    min_area_m2: float = 500.0
    max_area_m2: float = 2.0e6
    sliver_width_m: float = 15.0
    sliver_aspect: float = 10.0
    water_share: float = 0.5
    close_boundary: bool = True
    snap_m: float = 1e-3      # road ends this close to another road are joined to it (0: off; at most MAX_SNAP_M)


@dataclass
class Faces:
    """All faces of the road network, their rectangles and their classification."""

    polygons: List[Polygon]
    rects: np.ndarray  # (n, 5) minimum rotated rectangle: cx, cy, angle, long side, short side
    status: np.ndarray  # str per face: block / small / huge / sliver / water
    at_edge: np.ndarray  # bool per face: bounded by the closing hull, not by roads alone

    @property
    def is_block(self) -> np.ndarray:
        return self.status == BLOCK


def _faces_of(lines: BaseGeometry) -> List[Polygon]:
    """Node the lines (GEOS unary union) and polygonize them, in GEOS alone.

    shapely 1.8's ``unary_union`` and ``polygonize`` wrap every one of the ~10^5 segments in a Python
    object first, which costs more than the geometry work itself.
    """
    if SHAPELY_2:
        collection = shapely.polygonize([shapely.union_all(lines)])
    else:
        noded = geom_factory(lgeos.GEOSUnaryUnion(lines._geom))
        array = (ctypes.c_void_p * 1)(noded._geom)
        collection = geom_factory(lgeos.GEOSPolygonize(array, 1))
    return [face for face in getattr(collection, "geoms", []) if face.area > 0.0]


def polygonise(roads: Optional[MultiLineString], close_boundary: bool = True, snap_m: float = 1e-3,
               report: Optional[Dict[str, int]] = None) -> Tuple[List[Polygon], np.ndarray]:
    """Faces of the noded road network and whether each is bounded by the closing hull.

    Road ends within ``snap_m`` of another road are joined to it first (``snap_road_ends``; their number
    goes to ``report["road_ends_snapped"]``); GEOS unary_union nodes the lines, polygonize finds the faces.
    """
    if roads is None or roads.is_empty:
        raise InputError("no road lines to build blocks from (empty layer, or no road of the chosen classes)")
    if snap_m > 0:
        roads, snapped = snap_road_ends(roads, snap_m)
        if report is not None:
            report["road_ends_snapped"] = snapped
    hull = roads.convex_hull
    closing = hull.exterior if close_boundary and isinstance(hull, Polygon) else None
    faces = _faces_of(roads if closing is None else _with_ring(roads, closing))
    if not faces or (closing is not None and len(faces) == 1 and faces[0].equals(hull)):
        raise InputError("the road lines enclose no area: they form no city block "
                         "(are they closed into a network? are the right road classes chosen?)")
    at_edge = np.zeros(len(faces), dtype=bool)
    if closing is not None:
        rings = exterior_rings(faces)
        on_ring = ~vectorized.contains(hull.buffer(-0.01), rings.xy[:, 0], rings.xy[:, 1])
        touching = np.unique(rings.owner()[on_ring])
        at_edge[touching] = [faces[i].exterior.intersection(closing).length > 1.0 for i in touching]
    return faces, at_edge


# ------------------------------------------------------------------------------------------ snapping ends

#: cell side (m) of the grid that pairs road ends with the segments near them (a longer segment is
#: registered in the cells of each of its pieces of at most this length)
_CELL_M = 50.0
#: candidate (end, segment) pairs measured at once: bounds the memory of a dense network
_PAIRS_AT_ONCE = 2_000_000


def _line_arrays(roads: MultiLineString) -> Tuple[np.ndarray, np.ndarray, List[Tuple[int, int]], bytes]:
    """(vertices (V, 2), first vertex of each line (n + 1 offsets), each line's byte span in the WKB, the
    WKB) of a MultiLineString; the WKB made 2-D little-endian first where it is not."""
    data = roads.wkb
    spans: List[Tuple[int, int]] = []
    if data[0] == 1 and struct.unpack_from("<I", data, 1)[0] == 5:
        offset, unpack = 9, struct.Struct("<BII").unpack_from
        for _ in range(struct.unpack_from("<I", data, 5)[0]):
            order, kind, count = unpack(data, offset)
            if order != 1 or kind != 2:
                spans = []
                break
            spans.append((offset, count))
            offset += 9 + 16 * count
    if not spans and not roads.is_empty:
        lines = [LineString(np.asarray(g.coords)[:, :2]) for g in getattr(roads, "geoms", [roads])]
        return _line_arrays(MultiLineString(lines)) if lines else (np.zeros((0, 2)), np.zeros(1, np.int64), [], data)
    counts = np.array([c for _, c in spans], dtype=np.int64)
    starts = np.array([o + 9 for o, _ in spans], dtype=np.int64)
    size = 16 * counts
    raw = np.frombuffer(data, dtype=np.uint8)
    index = np.repeat(starts - (np.cumsum(size) - size), size) + np.arange(int(size.sum()))
    xy = raw[index].view("<f8").reshape(-1, 2) if len(index) else np.zeros((0, 2))
    return xy, np.concatenate([[0], np.cumsum(counts)]), [(o, 9 + 16 * c) for o, c in spans], data


def _cell_pairs(a: np.ndarray, b: np.ndarray, tolerance: float, origin: np.ndarray, width: int):
    """(cell key, segment) of every grid cell that a segment's pieces (at most ``_CELL_M`` long), grown by
    ``tolerance``, reach."""
    pieces = np.maximum(1, np.ceil(np.hypot(*(b - a).T) / _CELL_M)).astype(np.int64)
    segment = np.repeat(np.arange(len(a)), pieces)
    j = (np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces))[:, None]
    k = pieces[segment][:, None]
    start = a[segment] + (b - a)[segment] * (j / k)
    end = a[segment] + (b - a)[segment] * ((j + 1) / k)
    low = np.floor((np.minimum(start, end) - tolerance - origin) / _CELL_M).astype(np.int64)
    high = np.floor((np.maximum(start, end) + tolerance - origin) / _CELL_M).astype(np.int64)
    columns, rows = high[:, 0] - low[:, 0] + 1, high[:, 1] - low[:, 1] + 1
    counts = columns * rows
    owner = np.repeat(np.arange(len(segment)), counts)
    local = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    keys = (low[owner, 0] + local // rows[owner]) * width + (low[owner, 1] + local % rows[owner])
    return keys, segment[owner]


def _near_pairs(points: np.ndarray, a: np.ndarray, b: np.ndarray, tolerance: float) -> Tuple[np.ndarray, ...]:
    """(point, segment, parameter along the segment, distance) of every point within ``tolerance`` of a
    segment a-b that does not have the point as one of its two ends."""
    origin = np.minimum(points.min(0), np.minimum(a.min(0), b.min(0))) - 2 * tolerance
    top = np.maximum(points.max(0), np.maximum(a.max(0), b.max(0))) + 2 * tolerance
    width = int(np.floor((top[1] - origin[1]) / _CELL_M)) + 2
    keys, segment = _cell_pairs(a, b, tolerance, origin, width)
    order = np.argsort(keys, kind="stable")
    keys, segment = keys[order], segment[order]
    cell = np.floor((points - origin) / _CELL_M).astype(np.int64)
    point_keys = cell[:, 0] * width + cell[:, 1]
    lo, hi = np.searchsorted(keys, point_keys, "left"), np.searchsorted(keys, point_keys, "right")
    per_point = hi - lo
    found = []
    start = 0
    while start < len(points):                    # points in chunks of at most _PAIRS_AT_ONCE candidates
        stop = start + max(1, int(np.searchsorted(np.cumsum(per_point[start:]), _PAIRS_AT_ONCE, "right")))
        n = per_point[start:stop]
        p = np.repeat(np.arange(start, stop), n)
        s = segment[np.repeat(lo[start:stop] - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))]
        pa, ab = points[p] - a[s], b[s] - a[s]
        length2 = (ab ** 2).sum(1)
        t = np.clip(np.divide((pa * ab).sum(1), length2, out=np.zeros(len(p)), where=length2 > 0), 0.0, 1.0)
        distance = np.hypot(*(pa - t[:, None] * ab).T)
        keep = (distance <= tolerance) & ~(points[p] == a[s]).all(1) & ~(points[p] == b[s]).all(1)
        found.append((p[keep], s[keep], t[keep], distance[keep]))
        start = stop
    return tuple(np.concatenate([f[i] for f in found]) for i in range(4))


def snap_road_ends(roads: MultiLineString, tolerance: float) -> Tuple[MultiLineString, int]:
    """``roads`` with each line end that lies within ``tolerance`` of a segment of a line that does not
    pass exactly through it inserted into that line (into its nearest such segment), and how many ends
    were joined so. Only vertices are added, none moved: a network noded exactly comes back unchanged."""
    xy, first, spans, data = _line_arrays(roads)
    if len(spans) == 0 or len(xy) < 2:
        return roads, 0
    line_of = np.repeat(np.arange(len(spans)), np.diff(first))
    heads = np.flatnonzero(line_of[:-1] == line_of[1:])          # segment k runs from vertex k to k + 1
    if len(heads) == 0:
        return roads, 0
    ends = np.concatenate([xy[first[:-1]], xy[first[1:] - 1]])
    ends = ends[np.lexsort((ends[:, 1], ends[:, 0]))]
    ends = ends[np.concatenate([[True], (ends[1:] != ends[:-1]).any(1)])]      # each end point once
    p, s, t, distance = _near_pairs(ends, xy[heads], xy[heads + 1], tolerance)
    if len(p) == 0:
        return roads, 0
    line = line_of[heads[s]]
    order = np.lexsort((distance, line, p))                      # the nearest segment of each line per end
    p, s, t, line = p[order], s[order], t[order], line[order]
    nearest = np.ones(len(p), dtype=bool)
    nearest[1:] = (p[1:] != p[:-1]) | (line[1:] != line[:-1])
    inserts: Dict[int, List[Tuple[int, float, int]]] = {}
    for end, seg, along, owner in zip(p[nearest].tolist(), s[nearest].tolist(), t[nearest].tolist(),
                                      line[nearest].tolist()):
        inserts.setdefault(owner, []).append((int(heads[seg]), along, end))
    pieces, previous = [data[:5], struct.pack("<I", len(spans))], 9
    for owner in sorted(inserts):
        out, vertex_from = [], first[owner]
        for vertex, _, end in sorted(inserts[owner]):
            out += [xy[vertex_from:vertex + 1], ends[end][None, :]]
            vertex_from = vertex + 1
        out.append(xy[vertex_from:first[owner + 1]])
        offset, size = spans[owner]
        pieces += [data[previous:offset], LineString(np.concatenate(out)).wkb]
        previous = offset + size
    pieces.append(data[previous:])
    return wkb.loads(b"".join(pieces)), int(len(np.unique(p[nearest])))


def _with_ring(roads: MultiLineString, ring) -> MultiLineString:
    """``roads`` plus one more line, through WKB (no Python object per road)."""
    data = roads.wkb
    count = int.from_bytes(data[5:9], "little" if data[0] == 1 else "big")
    extra = LineString(ring.coords).wkb
    if data[0] != 1 or extra[0] != 1:
        return MultiLineString(list(roads.geoms) + [LineString(ring.coords)])
    return wkb.loads(data[:5] + (count + 1).to_bytes(4, "little") + data[9:] + extra)


def share_covered(faces: Sequence[Polygon], cover: Sequence[Polygon]) -> np.ndarray:
    """Share of each face's area covered by the union of ``cover`` polygons."""
    shares = np.zeros(len(faces))
    if not cover:
        return shares
    with warnings.catch_warnings():  # shapely 1.8 announces the 2.0 STRtree API change
        warnings.simplefilter("ignore")
        tree = STRtree(list(cover))
    for i, face in enumerate(faces):
        hits = [c for c in tree.query(face) if c.intersects(face)]
        if hits:
            shares[i] = unary_union(hits).intersection(face).area / face.area
    return shares


def classify_faces(polygons: List[Polygon], at_edge: np.ndarray, occupied: np.ndarray,
                   water: Sequence[Polygon], options: BlockOptions = BlockOptions()) -> Faces:
    """Classify faces; ``occupied[i]`` says whether face i holds a building centroid."""
    area = np.array([face.area for face in polygons])
    in_range = (area >= options.min_area_m2) & (area <= options.max_area_m2)
    rects = np.zeros((len(polygons), 5))
    rects[in_range] = min_area_rects(hull_rings([polygons[i] for i in np.flatnonzero(in_range)]))
    width = rects[:, 4]
    aspect = np.divide(rects[:, 3], width, out=np.full(len(polygons), np.inf), where=width > 0)
    status = np.full(len(polygons), BLOCK, dtype=object)
    thin = (width < options.sliver_width_m) | (aspect > options.sliver_aspect)
    status[thin & ~occupied] = SLIVER
    candidates = np.flatnonzero(status == BLOCK)
    water_share = share_covered([polygons[i] for i in candidates], water)
    status[candidates[water_share >= options.water_share]] = WATER
    status[area < options.min_area_m2] = SMALL
    status[area > options.max_area_m2] = HUGE
    return Faces(polygons=polygons, rects=rects, status=status.astype(str), at_edge=at_edge)
