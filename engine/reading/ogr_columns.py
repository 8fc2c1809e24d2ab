"""Reading OGR layers: a batch of columns at a time through GDAL's Arrow stream where that is known to give
what OGR's per-feature reading gives, feature by feature everywhere else.

The Arrow stream (no Python call per feature or field) serves the files whose drivers and field types were
checked against per-feature reading: OSM files (every field text) and the city graph GeoPackages this
engine writes (integer, real and text fields). GDAL 3.6's Arrow readers of other formats differ from its
per-feature reading: FlatGeobuf streams forever from an empty layer or a spatial filter that matches
nothing, GeoPackage and FlatGeobuf test a spatial filter on bounding boxes only, float32 fields lose their
double values, list and date fields change type, and text is not recoded; so ``feature_rows`` reads any
other layer one feature at a time.

A GeoPackage is SQLite, whose columns take a value of any kind: OGR reads text or bytes in a number column as
0, without a word, so ``text_in_number_column`` finds such a value first.

Columns: text as ``str`` (``None`` where NULL), numbers as a numpy array of their type (floats with NaN
where any value is NULL), or with ``as_objects`` what ``ogr.Feature.GetField`` gives for text and number
fields (Python ``str``, ``int``, ``float`` or ``None``); geometries as WKB ``bytes`` (``None`` where NULL).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import ogr

from ..common.errors import InputError

#: features a batch: bounds the memory of a batch's geometries (Queens' 49,928 polygons read in batches of
#: 8,192 peaked at 235 MB against 278 MB in GDAL's default 65,536, and read no slower: a one-off measurement)
BATCH = 8192
#: OGR's field types of numbers
NUMBER_TYPES = (ogr.OFTInteger, ogr.OFTInteger64, ogr.OFTReal)
#: field types the Arrow stream gives as per-feature reading does
PLAIN_TYPES = (ogr.OFTString,) + NUMBER_TYPES
#: names OGR's ``SetIgnoredFields`` takes for the geometry and the style, never to pass as field names
_RESERVED = ("OGR_GEOMETRY", "OGR_STYLE")

Row = Tuple[Dict[str, object], Optional[bytes], int]     # (values by name, WKB or None, feature id)


@dataclass
class ColumnBatch:
    columns: Dict[str, np.ndarray]     # field name -> values, see the module's docstring
    geometries: List[Optional[bytes]]
    fids: np.ndarray                   # int64


def column_batches(layer: ogr.Layer, names: Optional[Sequence[str]] = None,
                   as_objects: bool = False) -> Iterator[ColumnBatch]:
    """The layer's features in batches through the Arrow stream; ``names``: only these fields (default:
    all; the others are ignored while the stream runs, and an attribute filter must use only read fields).
    Meant for the layers the module's docstring names."""
    definition = layer.GetLayerDefn()
    fields = [definition.GetFieldDefn(i).GetName() for i in range(definition.GetFieldCount())]
    wanted = fields if names is None else [n for n in fields if n in set(names)]
    kept = set(wanted)
    skipped = [n for n in fields if n not in kept and n.upper() not in _RESERVED]
    geometry_name = (layer.GetGeometryColumn() or "wkb_geometry") if layer.GetGeomType() != ogr.wkbNone else None
    fid_name = layer.GetFIDColumn() or "OGC_FID"
    layer.SetIgnoredFields(skipped)                  # not converted at all
    try:
        for batch in layer.GetArrowStreamAsNumPy(options=["INCLUDE_FID=YES", f"MAX_FEATURES_IN_BATCH={BATCH}"]):
            geometries: List[Optional[bytes]] = []
            if geometry_name is not None:
                if geometry_name not in batch:
                    raise RuntimeError(f"layer {layer.GetName()!r}: no geometry column {geometry_name!r} in "
                                       "GDAL's Arrow stream")
                mask = np.ma.getmaskarray(batch[geometry_name])
                geometries = [None if m or g is None else bytes(g)
                              for g, m in zip(np.ma.getdata(batch[geometry_name]), mask)]
            yield ColumnBatch({name: field_values(batch[name], as_objects) for name in wanted}, geometries,
                              np.asarray(np.ma.getdata(batch[fid_name]), dtype=np.int64))
    finally:
        layer.SetIgnoredFields([])


def field_values(values, as_objects: bool = False) -> np.ndarray:
    """One batch's column: text decoded (None for NULL; bytes that are not UTF-8 kept as escapes, as
    ``GetField`` does); numbers as read, or floats with NaN for NULL (with ``as_objects``: Python numbers,
    None for NULL)."""
    mask = np.ma.getmaskarray(values)
    data = np.ma.getdata(values)
    if data.dtype.kind == "S":
        return np.array([None if m else v.decode("utf-8", "surrogateescape") for v, m in zip(data, mask)],
                        dtype=object)
    if as_objects:
        out = np.empty(len(data), dtype=object)
        out[:] = [None if m else v for v, m in zip(data.tolist(), mask.tolist())]
        return out
    return np.where(mask, np.nan, data.astype(float)) if mask.any() else np.asarray(data)


def feature_rows(layer: ogr.Layer, names: Dict[str, str], arrow: bool) -> Iterator[Row]:
    """(values, WKB, feature id) of every feature of ``layer`` (filters applied); ``names``: the fields to
    read, by the key each value gets. ``arrow``: the layer is one whose Arrow stream was checked (an OSM
    file, the module's docstring): then it is read through it when every wanted field has a
    ``PLAIN_TYPES`` type (and GDAL has the stream: 3.6 and later); otherwise with one ``GetNextFeature`` and
    ``GetField`` per feature and field."""
    definition = layer.GetLayerDefn()
    index = {definition.GetFieldDefn(i).GetName(): i for i in range(definition.GetFieldCount())}
    if arrow and hasattr(layer, "GetArrowStreamAsNumPy") and \
            all(definition.GetFieldDefn(index[n]).GetType() in PLAIN_TYPES for n in names.values()):
        for batch in column_batches(layer, list(names.values()), as_objects=True):
            columns = [(key, batch.columns[name]) for key, name in names.items()]
            for k, data in enumerate(batch.geometries):
                yield {key: column[k] for key, column in columns}, data, int(batch.fids[k])
        return
    fields = [(key, index[name]) for key, name in names.items()]
    for feature in layer:
        geometry = feature.GetGeometryRef()
        yield ({key: feature.GetField(i) for key, i in fields},
               None if geometry is None else bytes(geometry.ExportToWkb()), feature.GetFID())


def read_columns(layer: ogr.Layer) -> Tuple[Dict[str, np.ndarray], List[Optional[bytes]]]:
    """Every feature of a city graph layer: its columns (each concatenated over the batches) and its
    geometries."""
    parts: Dict[str, List[np.ndarray]] = {}
    geometries: List[Optional[bytes]] = []
    for batch in column_batches(layer):
        for name, values in batch.columns.items():
            parts.setdefault(name, []).append(values)
        geometries.extend(batch.geometries)
    definition = layer.GetLayerDefn()
    columns = {}
    for i in range(definition.GetFieldCount()):
        name = definition.GetFieldDefn(i).GetName()
        chunks = parts.get(name, [])
        if any(c.dtype == object for c in chunks):
            columns[name] = np.concatenate([c.astype(object) for c in chunks])
        elif any(np.isnan(c).any() for c in chunks if c.dtype.kind == "f"):
            columns[name] = np.concatenate([c.astype(float) for c in chunks])
        else:
            columns[name] = np.concatenate(chunks) if chunks else np.zeros(0)
    return columns, geometries


def _quoted(name: str) -> str:
    """An SQL identifier."""
    return '"' + name.replace('"', '""') + '"'


def text_in_number_column(dataset: ogr.DataSource, layer: ogr.Layer) -> Optional[Tuple[str, int, str]]:
    """The first (column, feature id, value as text) of a GeoPackage layer whose number column holds text or
    bytes (SQLite allows it; OGR would read 0); None when every number column holds numbers and NULLs only,
    and for a file of another driver. One pass over the table, in SQLite."""
    if dataset.GetDriver().GetName() != "GPKG":
        return None
    definition = layer.GetLayerDefn()
    numbers = [definition.GetFieldDefn(i).GetName() for i in range(definition.GetFieldCount())
               if definition.GetFieldDefn(i).GetType() in NUMBER_TYPES]
    if not numbers:
        return None
    kinds = ", ".join(f"typeof({_quoted(n)})" for n in numbers)
    values = ", ".join(f"CAST({_quoted(n)} AS TEXT)" for n in numbers)
    wrong = " OR ".join(f"typeof({_quoted(n)}) NOT IN ('integer', 'real', 'null')" for n in numbers)
    fid = _quoted(layer.GetFIDColumn() or "fid")
    result = dataset.ExecuteSQL(f"SELECT '' || {fid}, {kinds}, {values} FROM {_quoted(layer.GetName())} "
                                f"WHERE {wrong} LIMIT 1")
    if result is None:
        return None
    try:
        feature = result.GetNextFeature()
        if feature is None:
            return None
        for k, name in enumerate(numbers):
            if feature.GetField(1 + k) not in ("integer", "real", "null"):
                return name, int(feature.GetField(0)), str(feature.GetField(1 + len(numbers) + k))
        return None
    finally:
        dataset.ReleaseResultSet(result)


def refuse_text_in_numbers(dataset: ogr.DataSource, layer: ogr.Layer, path: str, remedy: str) -> None:
    """An InputError naming the file, layer, column and feature where a number column holds text
    (``text_in_number_column``); ``remedy`` ends the message (what to do)."""
    text = text_in_number_column(dataset, layer)
    if text is not None:
        column, fid, value = text
        raise InputError(f"{path}: column {column!r} of layer {layer.GetName()!r} holds the text {value[:40]!r} "
                         f"(feature {fid}), not a number; {remedy}")
