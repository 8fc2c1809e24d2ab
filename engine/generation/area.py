"""The blocks a planner regenerates: those whose centroid lies inside an area, or given by id (issue 27).

The area is a polygon layer of any OGR source (``PATH`` or ``PATH|layername=NAME``) in any CRS; its
polygons are brought into the city graph's CRS and joined, and a block is regenerated where its centroid
lies inside them (on the boundary counts as inside). A block whose centroid lies outside the block itself (a U
or L shape, about 3 % of the blocks of Porto, San Francisco or Queens) is placed by a point inside it instead
(``inner_point``), so that selecting blocks on the map selects exactly those blocks.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from osgeo import ogr, osr
from shapely import wkb
from shapely.geometry import Point
from shapely.ops import unary_union
from shapely.prepared import prep

from ..common.errors import InputError
from ..graph.citygraph import CityGraph
from ..reading.crs import srs_from_user
from ..reading.ogr_layers import split_uri


def area_polygons(source: str, crs: str):
    """The union of the polygons of ``source`` in the CRS ``crs``; an InputError for a source that cannot be
    read, has no CRS, or holds no polygon."""
    path, name = split_uri(source)
    try:
        data = ogr.Open(path)
    except RuntimeError as err:
        raise InputError(f"{source}: the area cannot be read ({err})") from err
    if data is None:
        raise InputError(f"{source}: the area cannot be read: not a vector file GDAL knows")
    layer = data.GetLayerByName(name) if name else data.GetLayer(0)
    if layer is None:
        raise InputError(f"{source}: no layer {name!r} in the area's file" if name else f"{source}: no layer")
    srs = layer.GetSpatialRef()
    if srs is None:
        raise InputError(f"{source}: the area has no CRS: give it one (its .prj, or the layer's CRS in QGIS)")
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    to_city = osr.CoordinateTransformation(srs, srs_from_user(crs))
    parts = []
    for feature in layer:
        geometry = feature.GetGeometryRef()
        if geometry is None or ogr.GT_Flatten(geometry.GetGeometryType()) not in (ogr.wkbPolygon, ogr.wkbMultiPolygon):
            continue
        geometry = geometry.Clone()
        if geometry.Transform(to_city) != 0:
            raise InputError(f"{source}: feature {feature.GetFID()} of the area cannot be brought into the city's CRS")
        shape = wkb.loads(bytes(geometry.ExportToWkb(ogr.wkbNDR)))
        parts.append(shape if shape.is_valid else shape.buffer(0))
    if not parts:
        raise InputError(f"{source}: the area holds no polygon")
    return unary_union(parts)


def blocks_in_area(graph: CityGraph, source: str) -> np.ndarray:
    """(bool per block) the blocks whose centroid lies inside the area ``source`` (module docstring); an
    InputError where none does."""
    return blocks_in_polygons(graph, area_polygons(source, graph.crs), source)


def inner_point(block, centroid) -> Point:
    """The block's centroid where it lies in the block, else a point inside the block."""
    point = Point(*centroid)
    return point if block.intersects(point) else block.representative_point()


def blocks_in_polygons(graph: CityGraph, area, label: str = "the area") -> np.ndarray:
    """(bool per block) the blocks whose centroid (``inner_point``) lies inside ``area`` (shapely, in the
    graph's CRS); an InputError naming ``label`` where none does."""
    prepared = prep(area)
    inside = np.array([prepared.intersects(inner_point(block, c)) for block, c in zip(graph.blocks, graph.centroids)],
                      dtype=bool)
    if not inside.any():
        raise InputError(f"{label}: no block of {graph.name or 'the city'} has its centroid inside the area "
                         "(is it over the city, in its CRS?)")
    return inside


def blocks_of_ids(graph: CityGraph, ids: Sequence[int]) -> np.ndarray:
    """(bool per block) the blocks ``ids``; an InputError for an id the city has not."""
    wrong = [i for i in ids if not 0 <= i < graph.n_blocks]
    if wrong:
        raise InputError(f"block id {wrong[0]} is not a block of {graph.name or 'the city'} (its ids are 0 to "
                         f"{graph.n_blocks - 1})")
    chosen = np.zeros(graph.n_blocks, dtype=bool)
    chosen[list(ids)] = True
    return chosen
