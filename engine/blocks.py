"""Stage 3: polygonise the road centrelines into faces and decide which faces are city blocks.

Thresholds (``BlockOptions``) follow the measured block statistics of our cities (data-stats.md):

* a face under ``min_area_m2`` (500 m2) is a traffic island or junction artefact: ``small``;
* a face over ``max_area_m2`` (2 km2) is a lake or rural interior, not a block: ``huge``;
* a face at least ``water_share`` (50 %) covered by water polygons is ``water``;
* a face whose minimum rotated rectangle is under ``sliver_width_m`` (15 m) wide or over
  ``sliver_aspect`` (10) long-to-wide is the median of a dual carriageway: ``sliver``, unless a building
  stands in it (then it is a narrow block, kept);
* every other face is a ``block``.

Dangles (dead ends) and cut edges bound no face, so polygonising drops them by construction.

An extract cuts the network at its edge, leaving the outermost buildings in no face (5 % of Queens).
With ``close_boundary`` (default) the convex hull of the roads closes the network: the faces between the
outermost roads and the hull become blocks flagged ``at_edge`` (truncated by the data extent, usable as
context; training may leave them out).
"""

from __future__ import annotations

import ctypes
import warnings
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np
import shapely
from shapely import vectorized, wkb
from shapely.geometry import LineString, MultiLineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union
from shapely.strtree import STRtree

from .errors import InputError
from .geometry import exterior_rings, hull_rings, min_area_rects

SHAPELY_2 = shapely.__version__.startswith("2")
if not SHAPELY_2:
    from shapely.geometry.base import geom_factory
    from shapely.geos import lgeos

BLOCK, SMALL, HUGE, SLIVER, WATER = "block", "small", "huge", "sliver", "water"


@dataclass(frozen=True)
class BlockOptions:
    min_area_m2: float = 500.0
    max_area_m2: float = 2.0e6
    sliver_width_m: float = 15.0
    sliver_aspect: float = 10.0
    water_share: float = 0.5
    close_boundary: bool = True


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


def polygonise(roads: Optional[MultiLineString], close_boundary: bool = True) -> Tuple[List[Polygon], np.ndarray]:
    """Faces of the noded road network and whether each is bounded by the closing hull.

    GEOS unary_union nodes the lines, polygonize finds the faces.
    """
    if roads is None or roads.is_empty:
        raise InputError("no road lines to build blocks from (empty layer, or no road of the chosen classes)")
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
