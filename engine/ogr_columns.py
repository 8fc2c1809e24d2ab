"""OGR layers read a batch of columns at a time through GDAL's Arrow stream: no Python call per feature
or field (the layer's spatial and attribute filters apply as usual).

A text column comes back as an object array of ``str`` (``None`` where NULL), a number column as a numpy
array of its type (as floats with NaN where any value is NULL), or, with ``as_objects``, every column as
an object array of what ``ogr.Feature.GetField`` gives (Python ``str``, ``int``, ``float`` or ``None``); the
geometries as WKB ``bytes`` (``None`` where NULL), and the features' ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import ogr


#: features a batch: bounds the memory of a batch's geometries (Queens' 49,928 polygons read in batches of
#: 8,192 peaked at 235 MB against 278 MB in GDAL's default 65,536, and read no slower: a one-off measurement)
BATCH = 8192


@dataclass
class ColumnBatch:
    columns: Dict[str, np.ndarray]     # field name -> values, see the module's docstring
    geometries: List[Optional[bytes]]
    fids: np.ndarray                   # int64


def column_batches(layer: ogr.Layer, names: Optional[Sequence[str]] = None,
                   as_objects: bool = False) -> Iterator[ColumnBatch]:
    """The layer's features (filters applied) in batches; ``names``: only these fields (default: all)."""
    definition = layer.GetLayerDefn()
    fields = [definition.GetFieldDefn(i).GetName() for i in range(definition.GetFieldCount())]
    wanted = fields if names is None else [n for n in fields if n in set(names)]
    skipped = [n for n in fields if n not in set(wanted)]
    geometry_name = (layer.GetGeometryColumn() or "wkb_geometry") if layer.GetGeomType() != ogr.wkbNone else None
    fid_name = layer.GetFIDColumn() or "OGC_FID"
    layer.SetIgnoredFields(skipped)                  # not converted at all
    try:
        for batch in layer.GetArrowStreamAsNumPy(options=["INCLUDE_FID=YES", f"MAX_FEATURES_IN_BATCH={BATCH}"]):
            geometries: List[Optional[bytes]] = []
            if geometry_name in batch:
                mask = np.ma.getmaskarray(batch[geometry_name])
                geometries = [None if m or g is None else bytes(g)
                              for g, m in zip(np.ma.getdata(batch[geometry_name]), mask)]
            yield ColumnBatch({name: field_values(batch[name], as_objects) for name in wanted}, geometries,
                              np.asarray(np.ma.getdata(batch[fid_name]), dtype=np.int64))
    finally:
        layer.SetIgnoredFields([])


def field_values(values, as_objects: bool = False) -> np.ndarray:
    """One batch's column: text decoded (None for NULL); numbers as read, or floats with NaN for NULL (with
    ``as_objects``: Python numbers, None for NULL)."""
    mask = np.ma.getmaskarray(values)
    data = np.ma.getdata(values)
    if data.dtype.kind == "S":
        return np.array([None if m else v.decode("utf-8") for v, m in zip(data, mask)], dtype=object)
    if as_objects:
        out = np.empty(len(data), dtype=object)
        out[:] = [None if m else v for v, m in zip(data.tolist(), mask.tolist())]
        return out
    return np.where(mask, np.nan, data.astype(float)) if mask.any() else np.asarray(data)


def read_columns(layer: ogr.Layer) -> Tuple[Dict[str, np.ndarray], List[Optional[bytes]]]:
    """Every feature of ``layer``: its columns (each concatenated over the batches) and its geometries."""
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
