"""The city graph GeoPackage: written (``write_city_graph``) and read back (``read_city_graph``).

File format (``citygraph.FORMAT_VERSION``), one GeoPackage per city, in the working (metric) CRS:

* ``blocks`` (polygon): ``block_id``, ``s_aspect``, ``s_area``, ``s_convexity``, ``s_centroid_dist``,
  ``at_edge`` (1 where the data extent, not a road, bounds it), ``n_buildings``, ``known`` (1 / 0), ``known_reason``, ``green_share``;
* ``buildings`` (polygon): ``building_id``, ``block_id`` (NULL if in no block), ``height`` (m, NULL if
  unknown), ``height_source``, ``source_id``, ``inside_share``, ``levels`` (the tagged storeys, NULL where
  none; format 2), ``attributes`` (the input feature's attributes as one JSON object text; format 2);
* ``block_edges`` (line between centroids): ``src``, ``dst``, ``distance`` (m), ``kind``;
* ``metadata`` (table): ``key``, ``value`` rows: format version, name, sources, CRSs, options, report,
  ``building_attribute_fields`` (format 2: JSON list of [name, kind] of the attributes, in the input's order).

Format 1 (before 0.9.5) had no ``levels`` and ``attributes``: such files still read, with ``levels`` None
(``heights.levels_of`` then derives them from heights that came from levels) and no attributes."""

from __future__ import annotations

import json
import os
import struct
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import ogr

from ..common.errors import InputError
from ..common.gpkg import GeoPackageDraft, add_layer, segment_wkb, write_geopackage, write_records
from ..common.polygon_store import PolygonStore, wkb_at
from ..common.runtime import collector_paused
from ..reading.crs import srs_from_user
from ..reading.ogr_columns import read_columns, refuse_text_in_numbers
from ..reading.osm_tags import STOREY_HEIGHT_M
from .citygraph import CityGraph, FORMAT_VERSION
from .features import FEATURE_NAMES, block_centroids


#: the formats ``read_city_graph`` reads (1: without levels and attributes)
READABLE_FORMATS = ("1", "2")
#: the kinds of the buildings' input attributes (``metadata.building_attribute_fields``)
ATTRIBUTE_KINDS = ("int", "int64", "real", "str")


#: Field schemas of the three layers as (name, "int" | "real" | "str"); shared by every writer.
BLOCK_FIELDS: List[Tuple[str, str]] = [("block_id", "int")] + [(n, "real") for n in FEATURE_NAMES] + [
    ("at_edge", "int"), ("n_buildings", "int"), ("known", "int"), ("known_reason", "str"), ("green_share", "real")]
BUILDING_FIELDS: List[Tuple[str, str]] = [("building_id", "int"), ("block_id", "int"), ("height", "real"),
                                          ("height_source", "str"), ("source_id", "str"), ("inside_share", "real"),
                                          ("levels", "real"), ("attributes", "str")]
#: the buildings' columns that format 1 did not have
FORMAT_2_BUILDING_COLUMNS = ("levels", "attributes")
EDGE_FIELDS: List[Tuple[str, str]] = [("src", "int"), ("dst", "int"), ("distance", "real"), ("kind", "str")]


def block_records(graph: CityGraph) -> Iterator[Tuple[bytes, List]]:
    """(geometry, row in BLOCK_FIELDS order) of every block."""
    n_buildings = graph.n_buildings_per_block
    for i in range(graph.n_blocks):
        yield wkb_at(graph.blocks, i), [i, *map(float, graph.features[i]), int(graph.at_edge[i]), int(n_buildings[i]),
                                int(graph.known[i]), graph.known_reason[i], float(graph.green_share[i])]


def building_records(graph: CityGraph) -> Iterator[Tuple[bytes, List]]:
    """(geometry, row in BUILDING_FIELDS order) of every building; block_id None where unassigned; levels
    NaN (NULL) where none (a graph of format 1: those that came from levels), attributes None where none."""
    levels = graph_levels(graph)
    attributes = graph.building_attributes if graph.building_attributes is not None else [None] * len(graph.buildings)
    for i in range(len(graph.buildings)):
        block = int(graph.building_block[i])
        yield wkb_at(graph.buildings, i), [i, block if block >= 0 else None, float(graph.heights[i]), graph.height_sources[i],
                         graph.building_source_ids[i], float(graph.inside_share[i]), float(levels[i]), attributes[i]]


def graph_levels(graph: CityGraph) -> np.ndarray:
    """The tagged storeys per building (NaN where none): ``graph.levels``, or for a graph of format 1 the
    storeys of the heights that came from levels (the only ones it knows)."""
    if graph.levels is not None:
        return np.asarray(graph.levels, dtype=float)
    from_levels = np.array([s == "levels" for s in graph.height_sources], dtype=bool)
    return np.where(from_levels, np.asarray(graph.heights, dtype=float) / STOREY_HEIGHT_M, np.nan)


def edge_records(graph: CityGraph) -> Iterator[Tuple[bytes, List]]:
    """(WKB line between the centroids, row in EDGE_FIELDS order) of every edge."""
    centres, distance = graph.centroids, graph.edge_distance
    for (i, j), d, kind in zip(graph.edges, distance, graph.edge_kind):
        yield segment_wkb(centres[i], centres[j]), [int(i), int(j), float(d), str(kind)]


@collector_paused()
def write_city_graph(graph: CityGraph, path: str) -> None:
    """Write the city graph GeoPackage atomically: completely, or not at all."""
    def fill(dataset: GeoPackageDraft) -> None:
        srs = srs_from_user(graph.crs)
        for name, kind, fields, records in (("blocks", ogr.wkbPolygon, BLOCK_FIELDS, block_records(graph)),
                                            ("buildings", ogr.wkbPolygon, BUILDING_FIELDS, building_records(graph)),
                                            ("block_edges", ogr.wkbLineString, EDGE_FIELDS, edge_records(graph))):
            write_records(add_layer(dataset, name, srs, kind, fields), records)
        meta = add_layer(dataset, "metadata", None, ogr.wkbNone, [("key", "str"), ("value", "str")])
        metadata = {**graph.metadata, "format_version": FORMAT_VERSION,
                    "building_attribute_fields": json.dumps([list(f) for f in graph.attribute_fields],
                                                            ensure_ascii=False)}
        write_records(meta, ((None, [k, v]) for k, v in metadata.items()))

    write_geopackage(path, fill)


#: the columns each layer of the file must have (``metadata``: key and value)
REQUIRED_COLUMNS = {"metadata": ["key", "value"], "blocks": [n for n, _ in BLOCK_FIELDS if n != "n_buildings"],
                    "buildings": [n for n, _ in BUILDING_FIELDS], "block_edges": ["src", "dst", "kind"]}
#: format 1's buildings layer: without levels and attributes
REQUIRED_COLUMNS_1 = {**REQUIRED_COLUMNS,
                      "buildings": [n for n, _ in BUILDING_FIELDS if n not in FORMAT_2_BUILDING_COLUMNS]}


def _read_layer(dataset, name: str, path: str, required: Optional[Dict[str, List[str]]] = None
                ) -> Tuple[Dict[str, np.ndarray], List[Optional[bytes]]]:
    """The columns and the WKB geometries of a layer of the file (``ogr_columns.read_columns``); a missing
    layer or column, or text in a number column, is an InputError naming it."""
    layer = dataset.GetLayerByName(name)
    if layer is None:
        raise InputError(f"{path}: not a COHO city graph file (no {name!r} layer); make one with 'prepare'")
    try:
        refuse_text_in_numbers(dataset, layer, path, "prepare the city again")
        columns, geometries = read_columns(layer)
    except RuntimeError as err:
        raise InputError(f"{path}: layer {name!r} cannot be read ({err})") from err
    missing = [c for c in (required or REQUIRED_COLUMNS)[name] if c not in columns]
    if missing:
        raise InputError(f"{path}: layer {name!r} has no column {', '.join(map(repr, missing))}: not a city graph "
                         f"file as 'prepare' writes it; prepare the city again")
    return columns, geometries


def _not_a_polygon(data: bytes) -> Optional[str]:
    """Why the WKB ``data`` is not a non-empty polygon (what 'prepare' writes), or None when it is one."""
    try:
        order = "<" if data[0] == 1 else ">"
        code = struct.unpack(order + "I", data[1:5])[0]
        start = 9 if code & 0x20000000 else 5                  # EWKB with an SRID
        rings = struct.unpack(order + "I", data[start:start + 4])[0]
    except (IndexError, struct.error):
        return "a geometry that cannot be read"
    if (code & 0xFFFF) % 1000 != 3:
        return "a geometry that is not a polygon"
    return "an empty polygon" if rings == 0 else None


def _polygons(geometries: List[Optional[bytes]], ids: np.ndarray, layer: str, path: str) -> None:
    """Refuse a NULL geometry, one that is not a polygon or is empty, or one with a coordinate that is not a
    finite number."""
    from ..reading.ogr_layers import wkb_is_finite
    for i, data in enumerate(geometries):
        what = "no geometry" if data is None else _not_a_polygon(data)
        if what is None and not wkb_is_finite(data):
            what = "a coordinate that is not a finite number"
        if what is not None:
            raise InputError(f"{path}: feature {ids[i]} of layer {layer!r} has {what}; prepare the city again")


def _attribute_texts(column: np.ndarray, ids: np.ndarray, path: str) -> List[Optional[str]]:
    """The buildings' ``attributes`` (JSON text, None: none); text that is not JSON is an InputError."""
    texts = [None if v is None else str(v) for v in column]
    for i, text in enumerate(texts):
        if text is not None:
            try:
                json.loads(text)
            except ValueError:
                raise InputError(f"{path}: the attributes of building {ids[i]} are not JSON text; prepare the "
                                 f"city again") from None
    return texts


def _whole(column: np.ndarray, name: str, layer: str, path: str, allow_null: bool = False) -> np.ndarray:
    """A column of whole numbers as int64 (NULL as -1 where ``allow_null``); anything else an InputError."""
    values = column.astype(float) if column.dtype != object else \
        np.array([np.nan if v is None else v for v in column], dtype=float)
    null = np.isnan(values)
    if (null.any() and not allow_null) or not np.all(np.isfinite(values[~null])) or \
            not np.all(values[~null] == np.round(values[~null])):
        raise InputError(f"{path}: column {name!r} of layer {layer!r} holds a value that is not a whole number")
    return np.where(null, -1, values).astype(np.int64)


def read_city_graph(path: str) -> CityGraph:
    """Read a city graph GeoPackage written by ``write_city_graph``."""
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    try:
        dataset = ogr.Open(path, 0)
    except RuntimeError as err:
        raise InputError(f"{path}: not a GeoPackage GDAL can read ({err})") from err
    if dataset is None:
        raise InputError(f"{path}: not a GeoPackage GDAL can read")
    meta, _ = _read_layer(dataset, "metadata", path)
    metadata = dict(zip(meta.get("key", []), meta.get("value", [])))
    version = metadata.get("format_version")
    if version not in READABLE_FORMATS:
        raise InputError(f"{path}: city graph format {version!r}, this engine reads "
                         f"{' and '.join(map(repr, READABLE_FORMATS))}; prepare the city again")
    required = REQUIRED_COLUMNS if version == FORMAT_VERSION else REQUIRED_COLUMNS_1
    block, blocks = _read_layer(dataset, "blocks", path)
    block_ids = _whole(block["block_id"], "block_id", "blocks", path)
    _polygons(blocks, block_ids, "blocks", path)
    if not len(block_ids):
        raise InputError(f"{path}: layer 'blocks' holds no block; prepare the city again")
    order = np.argsort(block_ids, kind="stable")
    if not np.array_equal(block_ids[order], np.arange(len(order))):
        raise InputError(f"{path}: the block ids of layer 'blocks' are not 0 to {len(order) - 1}, each once; "
                         f"prepare the city again")
    block = {k: v[order] for k, v in block.items()}
    blocks = PolygonStore(blocks[i] for i in order)
    try:
        features = np.column_stack([block[n].astype(float) for n in FEATURE_NAMES]).reshape(-1, 4)
    except (TypeError, ValueError) as err:
        raise InputError(f"{path}: a shape feature column of layer 'blocks' is not numeric ({err})") from err
    if not np.isfinite(features).all():
        raise InputError(f"{path}: a block's shape features (s_*) are NULL or not finite; prepare the city again")
    building, buildings = _read_layer(dataset, "buildings", path, required)
    building_ids = _whole(building["building_id"], "building_id", "buildings", path)
    _polygons(buildings, building_ids, "buildings", path)
    order = np.argsort(building_ids, kind="stable")
    building = {k: v[order] for k, v in building.items()}
    buildings = PolygonStore(buildings[i] for i in order)   # made shapely only where read
    owner = _whole(building["block_id"], "block_id", "buildings", path, allow_null=True)
    if len(owner) and (owner.min() < -1 or owner.max() >= len(blocks)):
        raise InputError(f"{path}: a building's block_id names no block of the file; prepare the city again")
    edge, _ = _read_layer(dataset, "block_edges", path)
    edges = np.column_stack([_whole(edge["src"], "src", "block_edges", path),
                             _whole(edge["dst"], "dst", "block_edges", path)]).reshape(-1, 2)
    if len(edges) and (edges.min() < 0 or edges.max() >= len(blocks)):
        raise InputError(f"{path}: an edge of layer 'block_edges' names no block of the file; prepare the city again")
    srs = dataset.GetLayerByName("blocks").GetSpatialRef()
    crs = metadata.get("working_crs") or (srs.ExportToWkt() if srs else "")

    def numbers(column: np.ndarray, default: float, dtype) -> np.ndarray:
        try:
            values = np.array([np.nan if v is None else v for v in column], dtype=float) \
                if column.dtype == object else column.astype(float)
        except (TypeError, ValueError) as err:
            raise InputError(f"{path}: a numeric column holds text ({err}); prepare the city again") from err
        if np.isinf(values).any():
            raise InputError(f"{path}: a numeric column holds an infinite value; prepare the city again")
        return np.where(np.isnan(values), default, values).astype(dtype)

    def texts(column: np.ndarray, default: str) -> List[str]:
        return [default if v is None else str(v) for v in column]

    def within(values: np.ndarray, low: float, high: float, what: str) -> np.ndarray:
        """``values`` (NaN: unknown) refused unless each known one lies in [low, high]."""
        known = values[~np.isnan(values)] if values.dtype.kind == "f" else values
        if len(known) and (known.min() < low or known.max() > high):
            raise InputError(f"{path}: {what} outside {low:g} to {high:g}; prepare the city again")
        return values

    counted = numbers(block["n_buildings"], 0, int) if "n_buildings" in block else None
    if counted is not None and not np.array_equal(counted, np.bincount(owner[owner >= 0], minlength=len(blocks))):
        raise InputError(f"{path}: the blocks' n_buildings do not match the buildings layer; prepare the city again")

    return CityGraph(
        name=metadata.get("name", ""), crs=crs, blocks=blocks, centroids=block_centroids(blocks), features=features,
        at_edge=within(numbers(block["at_edge"], 0, int), 0, 1, "at_edge").astype(bool),
        known=within(numbers(block["known"], 0, int), 0, 1, "known").astype(bool),
        known_reason=texts(block["known_reason"], ""), green_share=numbers(block["green_share"], 0.0, float),
        buildings=buildings, building_block=owner,
        heights=within(numbers(building["height"], np.nan, float), 0.0, 1000.0, "a building height (m)"),
        height_sources=texts(building["height_source"], "missing"),
        building_source_ids=texts(building["source_id"], ""),
        inside_share=numbers(building["inside_share"], 1.0, float),
        edges=edges, edge_kind=np.array(texts(edge["kind"], ""), dtype=str).reshape(-1), metadata=metadata,
        levels=within(numbers(building["levels"], np.nan, float), 0.0, 1000.0, "a building's levels")
        if version != "1" else None,
        building_attributes=_attribute_texts(building["attributes"], building["building_id"], path)
        if version != "1" else None,
        attribute_fields=_attribute_fields(metadata, path) if version != "1" else [])


def city_graph_names(paths: Sequence[str]) -> List[str]:
    """The city name each city graph file records (its metadata only; an InputError for a file that is none)."""
    names = []
    for path in paths:
        try:
            dataset = ogr.Open(path) if os.path.isfile(path) else None
        except RuntimeError:
            dataset = None
        layer = dataset.GetLayerByName("metadata") if dataset is not None else None
        if layer is None:
            raise InputError(f"{path}: not a COHO city graph file (no 'metadata' table); make one with 'prepare'")
        names.append(next((f.GetField("value") for f in layer if f.GetField("key") == "name"), ""))
    return names


def _attribute_fields(metadata: Dict[str, str], path: str) -> List[Tuple[str, str]]:
    """The (name, kind) list of ``metadata.building_attribute_fields``; an InputError where it is damaged."""
    try:
        fields = json.loads(metadata.get("building_attribute_fields") or "[]")
        out = [(str(name), str(kind)) for name, kind in fields]
    except (ValueError, TypeError) as err:
        raise InputError(f"{path}: metadata 'building_attribute_fields' is not a JSON list of [name, kind] "
                         f"({err}); prepare the city again") from err
    if any(kind not in ATTRIBUTE_KINDS for _, kind in out):
        raise InputError(f"{path}: metadata 'building_attribute_fields' names a kind that is not one of "
                         f"{', '.join(ATTRIBUTE_KINDS)}; prepare the city again")
    return out
