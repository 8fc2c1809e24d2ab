"""Writing GeoPackages with OGR: atomically (complete or not at all), fast, NULL-aware."""

from __future__ import annotations

import os
import struct
import tempfile
from typing import Callable, Iterable, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import ogr, osr

ogr.UseExceptions()

Field = Tuple[str, str]   # (name, "int" | "real" | "str")
OGR_TYPES = {"int": ogr.OFTInteger, "real": ogr.OFTReal, "str": ogr.OFTString}


def write_geopackage(path: str, fill: Callable[[ogr.DataSource], None]) -> None:
    """Create a GeoPackage, let ``fill`` write its layers in one transaction, close it, and only then
    rename it onto ``path``: the file is written completely or not at all."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    handle, temporary = tempfile.mkstemp(suffix=".gpkg", dir=directory)
    os.close(handle)
    os.unlink(temporary)
    try:
        dataset = ogr.GetDriverByName("GPKG").CreateDataSource(temporary)
        dataset.StartTransaction()
        fill(dataset)
        dataset.CommitTransaction()
        del dataset  # the only reference: OGR closes the file here
        os.replace(temporary, path)
    finally:
        for leftover in (temporary, temporary + "-journal", temporary + "-wal", temporary + "-shm"):
            if os.path.exists(leftover):
                os.unlink(leftover)


def add_layer(dataset: ogr.DataSource, name: str, srs: Optional[osr.SpatialReference], geometry_type: int,
              fields: Sequence[Field]) -> ogr.Layer:
    options = ["FID=fid", "SPATIAL_INDEX=YES"] if geometry_type != ogr.wkbNone else ["FID=fid"]
    layer = dataset.CreateLayer(name, srs, geometry_type, options)
    for field_name, kind in fields:
        layer.CreateField(ogr.FieldDefn(field_name, OGR_TYPES[kind]))
    return layer


def write_records(layer: ogr.Layer, records: Iterable[Tuple[object, List]]) -> None:
    """One feature per (geometry, row); a geometry is a shapely geometry, WKB bytes or None. Each value is
    set with the setter of its field's type (OGR's generic ``SetField`` inspects every value in Python)."""
    definition = layer.GetLayerDefn()
    setters = [_SETTERS[definition.GetFieldDefn(i).GetType()] for i in range(definition.GetFieldCount())]
    for geometry, row in records:
        feature = ogr.Feature(definition)
        if geometry is not None:
            data = geometry if isinstance(geometry, bytes) else geometry.wkb
            feature.SetGeometryDirectly(ogr.CreateGeometryFromWkb(data))
        for index, (setter, value) in enumerate(zip(setters, row)):
            if value is None or (isinstance(value, float) and value != value):   # NaN: NULL
                feature.SetFieldNull(index)
            else:
                setter(feature, index, value)
        layer.CreateFeature(feature)


def _set_integer(feature: ogr.Feature, index: int, value) -> None:
    feature.SetFieldInteger64(index, int(value))


def _set_real(feature: ogr.Feature, index: int, value) -> None:
    feature.SetField(index, float(value))


def _set_text(feature: ogr.Feature, index: int, value) -> None:
    feature.SetFieldString(index, str(value))


_SETTERS = {ogr.OFTInteger: _set_integer, ogr.OFTInteger64: _set_integer, ogr.OFTReal: _set_real,
            ogr.OFTString: _set_text}


def segment_wkb(a: np.ndarray, b: np.ndarray) -> bytes:
    """WKB of the 2-D line from a to b."""
    return b"\x01" + struct.pack("<II4d", 2, 2, a[0], a[1], b[0], b[1])
