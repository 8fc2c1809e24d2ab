"""A layout as rows and as a file: the buildings' fields (``schema.BUILDING_FIELDS``, then the input attributes
the city graph's kept buildings carry), their rows, the blocks' rows, and the GeoPackage ``generate`` writes,
one pair of layers a variant (``schema.variant_layers``)."""

from __future__ import annotations

import json
from typing import Dict, Iterator, List, Tuple

import numpy as np
from osgeo import ogr

from ..common.gpkg import GeoPackageDraft, add_layer, write_geopackage, write_records
from ..common.polygon_store import wkb_at
from ..graph.citygraph import CityGraph
from ..reading.crs import srs_from_user
from .layout import Layout
from .schema import BLOCK_FIELDS, BUILDING_FIELDS, attribute_names, variant_layers

#: the bounds of the integer fields ("int": OGR's 32-bit integers; "int64"); a value beyond them is NULL
_INT32, _INT64 = 2 ** 31, 2 ** 63

def attribute_fields(graph: CityGraph) -> List[Tuple[str, str, str]]:
    """(field name in the layout, kind "int" / "int64" / "real" / "str", the input's own name) of every input attribute
    the city graph's buildings carry, in the input's order: the fields a layout's buildings layer has after
    ``schema.BUILDING_FIELDS`` (``schema.attribute_names``: a name colliding with a COHO field, or with
    an earlier attribute when case is ignored, gets ``schema.ATTRIBUTE_SUFFIX``). Empty for a city graph of
    format 1, which has no attributes."""
    names = [name for name, _ in graph.attribute_fields]
    return [(out, kind, name) for out, (name, kind) in zip(attribute_names(names), graph.attribute_fields)]


def building_fields(graph: CityGraph, attributes: bool = True) -> List[Tuple[str, str]]:
    """The fields of a layout's buildings layer: ``schema.BUILDING_FIELDS``, then (``attributes``) the input
    attributes' (``attribute_fields``)."""
    return list(BUILDING_FIELDS) + ([(out, kind) for out, kind, _ in attribute_fields(graph)] if attributes else [])


def building_attributes(graph: CityGraph, i: int) -> Dict[str, object]:
    """The input attributes of the city graph's building ``i`` by the input's own names (``{}`` where it
    has none: a city graph of format 1, or a building read without them)."""
    texts = graph.building_attributes
    if texts is None or texts[i] is None:
        return {}
    values = json.loads(texts[i])
    return values if isinstance(values, dict) else {}


def kept_attributes(graph: CityGraph, layout: Layout) -> Iterator[Tuple[int, Dict[str, object]]]:
    """(row in ``layout``, {input name: value}) of every kept building of ``layout`` (source ``prior`` or
    ``unassigned``), in the layout's order; values as the input gave them (``building_attributes``)."""
    for k, origin in enumerate(layout.origin):
        if origin >= 0:
            yield k, building_attributes(graph, origin)


def field_value(value, kind: str):
    """An input attribute's value for a layout field of ``kind``: a whole number for "int" / "int64", a
    number for "real", text for "str" (numbers as their text, lists as JSON); None (NULL) where it does not
    fit."""
    if value is None:
        return None
    if kind in ("int", "int64"):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        limit = _INT64 if kind == "int64" else _INT32
        return value if isinstance(value, int) and -limit <= value < limit else None
    if kind == "real":
        return float(value) if isinstance(value, (int, float)) else None
    if isinstance(value, str):
        try:
            value.encode("utf-8")
            return value
        except UnicodeEncodeError:                 # bytes that were not UTF-8 (kept by surrogateescape)
            return value.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    return json.dumps(value) if isinstance(value, list) else str(value)


def attribute_rows(graph: CityGraph, layout: Layout) -> Iterator[List]:
    """Per building of ``layout``, the values of ``attribute_fields`` (all None for generated buildings)."""
    fields = attribute_fields(graph)
    position = {name: (k, kind) for k, (_, kind, name) in enumerate(fields)}
    for origin in layout.origin:
        row = [None] * len(fields)
        if origin >= 0:
            for name, value in building_attributes(graph, origin).items():
                where = position.get(name)
                if where is not None:
                    row[where[0]] = field_value(value, where[1])
        yield row


def building_rows(graph: CityGraph, layout: Layout, attributes: bool = True):
    """(WKB, values in ``building_fields(graph, attributes)`` order) of every building of ``layout``: the
    ``schema.BUILDING_FIELDS``, then (``attributes``) the kept buildings' input attributes (NULL for
    generated ones and where a building has no value)."""
    extra = attribute_rows(graph, layout) if attributes and graph.attribute_fields else None
    for i in range(len(layout.footprints)):
        origin = layout.origin[i]
        row = [i, layout.block[i], layout.height[i], layout.height_source[i], layout.source[i],
               graph.building_source_ids[origin] if origin >= 0 else "", layout.confidence[i], layout.step[i]]
        if extra is not None:
            row.extend(next(extra))
        yield layout.footprints.wkb(i), row


def block_rows(graph: CityGraph, layout: Layout):
    """(WKB, values in ``schema.BLOCK_FIELDS`` order) of every block of the city."""
    generated = np.zeros(graph.n_blocks, dtype=bool)
    generated[layout.generated_blocks] = True
    for b in range(graph.n_blocks):
        confidence = 1.0 if not generated[b] else float(np.exp(layout.block_confidence[b]))
        yield wkb_at(graph.blocks, b), [b, int(generated[b]), int(layout.block_step[b]), confidence]


def write_layout(path: str, graph: CityGraph, layout: Layout) -> None:
    """The layers ``buildings`` (``schema.BUILDING_FIELDS``, then the input attributes of kept buildings:
    ``building_fields``) and ``blocks`` (``schema.BLOCK_FIELDS``)."""
    write_layouts(path, graph, [layout])


def write_layouts(path: str, graph: CityGraph, layouts: List[Layout]) -> None:
    """``write_layout``'s two layers for each of ``layouts`` (variants of one city), named by
    ``schema.variant_layers``: ``buildings`` and ``blocks`` for the first, ``buildings_2`` ... after it."""

    def fill(dataset: GeoPackageDraft) -> None:
        srs = srs_from_user(graph.crs)
        for k, layout in enumerate(layouts, start=1):
            buildings, blocks = variant_layers(k)
            write_records(add_layer(dataset, buildings, srs, ogr.wkbPolygon, building_fields(graph)),
                          building_rows(graph, layout))
            write_records(add_layer(dataset, blocks, srs, ogr.wkbPolygon, BLOCK_FIELDS), block_rows(graph, layout))

    write_geopackage(path, fill)
