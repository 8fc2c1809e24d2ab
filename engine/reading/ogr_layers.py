"""Opening OGR sources and their layers: ``PATH|layername=NAME``, compressed files, OSM files whose nodes are
not sorted, a layer's CRS and roles, finite extents, and OGR geometries as shapely polygons."""

from __future__ import annotations

import bz2
import logging
import math
import os
import shutil
import struct
from contextlib import contextmanager
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from osgeo import gdal, ogr, osr
from shapely import wkb
from shapely.errors import ShapelyError
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry
from shapely.validation import make_valid

from ..common.errors import InputError
from . import crs as crsmod
from .osm_tags import UINT
from .source_data import ReadOptions, SourceData

gdal.UseExceptions()
ogr.UseExceptions()


#: what GDAL's OSM driver says of a file whose nodes are not sorted by id (its fast node index needs them
#: sorted, as osmium sort leaves them; some extracts are not): such a file is read again with the
#: driver's slower general index (open option USE_CUSTOM_INDEXING=NO)
OSM_UNSORTED = "Non increasing node id"
OSM_GENERAL_INDEX = ("USE_CUSTOM_INDEXING=NO",)
#: set (one entry) when GDAL reported an unsorted OSM file while ``quiet_geometry_messages`` was on: the OSM
#: driver may then raise an exception without that message, or end a layer early without raising at all
#: (conveyal-r5-history/reisterstown-via-restriction.pbf); ``gdal_call`` looks here
_osm_unsorted_seen: List[str] = []


def _quiet_gdal_handler(error_class: int, number: int, message: str) -> None:
    """GDAL error handler that prints nothing and notes the OSM driver's unsorted-file error."""
    if OSM_UNSORTED in (message or "") and not _osm_unsorted_seen:
        _osm_unsorted_seen.append(message)


def _finite(values: Tuple[float, ...]) -> bool:
    """True when every value is a finite number (their sum is, unless it overflows: then each is checked)."""
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def _wkb_finite(data: bytes, offset: int = 0) -> Tuple[bool, int]:
    """Whether every coordinate of the WKB geometry at ``offset`` is finite, and the offset after it (ISO
    and extended WKB, 2-D to 4-D, any nesting)."""
    order = data[offset]
    uint = UINT[1 if order == 1 else 0]
    kind = uint.unpack_from(data, offset + 1)[0]
    offset += 5
    dims = 2 + bool(kind & 0x80000000) + bool(kind & 0x40000000)
    if kind & 0x20000000:                             # EWKB with an SRID
        offset += 4
    kind &= 0x0FFFFFFF
    dims += {1: 1, 2: 1, 3: 2}.get(kind // 1000, 0)
    base = kind % 1000
    prefix = "<" if order == 1 else ">"
    if base == 1:                                     # point (an empty one is NaN: finite enough)
        values = struct.unpack_from(f"{prefix}{dims}d", data, offset)
        return _finite(values) or all(v != v for v in values), offset + 8 * dims
    if base in (2, 8):                                # line string, circular string
        count = uint.unpack_from(data, offset)[0]
        values = struct.unpack_from(f"{prefix}{count * dims}d", data, offset + 4)
        return _finite(values), offset + 4 + 8 * dims * count
    if base in (3, 17):                               # polygon, triangle: rings
        rings = uint.unpack_from(data, offset)[0]
        offset += 4
        finite = True
        for _ in range(rings):
            count = uint.unpack_from(data, offset)[0]
            finite = finite and _finite(struct.unpack_from(f"{prefix}{count * dims}d", data, offset + 4))
            offset += 4 + 8 * dims * count
        return finite, offset
    parts = uint.unpack_from(data, offset)[0]         # multi-geometries, collections, compound curves
    offset += 4
    finite = True
    for _ in range(parts):
        part, offset = _wkb_finite(data, offset)
        finite = finite and part
    return finite, offset


def wkb_is_finite(data: bytes) -> bool:
    """True when every coordinate of the WKB geometry ``data`` is a finite number (False for NaN or
    infinite ones, and for WKB too short to hold its coordinates)."""
    try:
        return _wkb_finite(data)[0]
    except (IndexError, ValueError, struct.error):
        return False


def split_uri(uri: str) -> Tuple[str, Optional[str]]:
    """'PATH|layername=NAME' into its path and layer name."""
    path, _, rest = uri.partition("|")
    layer = None
    for part in rest.split("|"):
        key, _, value = part.partition("=")
        if not part.strip():
            continue
        if key.strip().lower() != "layername":     # e.g. QGIS's |layerid=N: not read, so not ignored either
            raise InputError(f"{uri}: {part!r} is not understood; name a layer as PATH|layername=NAME")
        if not value.strip():
            raise InputError(f"{uri}: |layername= names no layer")
        layer = value.strip()
    return path, layer


def gdal_path(path: str, scratch: str) -> str:
    """A path GDAL can open: gzip read in place (/vsigzip/), bzip2 unpacked into ``scratch`` first."""
    if path.endswith(".gz"):
        return "/vsigzip/" + os.path.abspath(path)
    if path.endswith(".bz2"):
        unpacked = os.path.join(scratch, os.path.basename(path)[:-4])
        try:
            with bz2.open(path, "rb") as packed, open(unpacked, "wb") as out:
                shutil.copyfileobj(packed, out, 1 << 20)
        except (EOFError, OSError, ValueError) as err:
            raise InputError(f"{path}: not a complete bzip2 file ({err or type(err).__name__})") from err
        return unpacked
    return path


def open_vector(uri: str, scratch: str, osm_options: Sequence[str] = ()) -> Tuple[gdal.Dataset, List[ogr.Layer]]:
    """Open a vector source read-only and return its dataset and the layers to use; ``osm_options``: open
    options for GDAL's OSM driver (an OSM file is then opened again with them)."""
    path, layer_name = split_uri(uri)
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    flags = gdal.OF_VECTOR | gdal.OF_READONLY
    try:
        dataset = gdal.OpenEx(gdal_path(path, scratch), flags)
        if osm_options and dataset is not None and is_osm(dataset):
            dataset = gdal.OpenEx(gdal_path(path, scratch), flags, open_options=list(osm_options))
    except RuntimeError as err:
        raise InputError(f"{path}: not a vector data source GDAL can read ({err})") from err
    if dataset is None or dataset.GetLayerCount() == 0:
        raise InputError(f"{path}: not a vector data source GDAL can read (no layers)")
    if layer_name is not None:
        layer = dataset.GetLayerByName(layer_name)
        if layer is None:
            names = [dataset.GetLayer(i).GetName() for i in range(dataset.GetLayerCount())]
            raise InputError(f"{path}: no layer named {layer_name!r} (layers: {', '.join(names)})")
        return dataset, [layer]
    return dataset, [dataset.GetLayer(i) for i in range(dataset.GetLayerCount())]


def is_osm(dataset: gdal.Dataset) -> bool:
    return dataset.GetDriver().ShortName == "OSM"


def layer_srs(layer: ogr.Layer, path: str, options: ReadOptions) -> osr.SpatialReference:
    srs = layer.GetSpatialRef()
    undefined = srs is not None and (srs.GetName() or "").lower().startswith("undefined")  # GPKG srs_id 0 / -1
    if srs is None or not srs.ExportToWkt() or srs.IsLocal() or undefined:
        if options.assume_crs is None:
            raise InputError(f"{path}: layer {layer.GetName()!r} has no CRS; pass its CRS (--crs EPSG:NNNN)")
        srs = crsmod.srs_from_user(options.assume_crs)
    srs = srs.Clone()
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return srs


def explode(geometry: BaseGeometry, kind: type) -> Iterator[BaseGeometry]:
    if isinstance(geometry, kind):
        yield geometry
    elif hasattr(geometry, "geoms"):
        for part in geometry.geoms:
            yield from explode(part, kind)


def polygons_of(geometry: BaseGeometry, data: SourceData, what: str) -> List[Polygon]:
    """Valid single polygons of a geometry: invalid ones repaired (GEOS make_valid), multi-parts exploded."""
    if geometry.is_empty:
        data.count(f"{what}_empty_skipped")
        return []
    if not geometry.is_valid:
        geometry = make_valid(geometry)
        data.count(f"{what}_invalid_repaired")
    parts = [p for p in explode(geometry, Polygon) if not p.is_empty and p.area > 0.0]
    if len(parts) > 1:
        data.count(f"{what}_multipart_exploded")
    return parts


def to_shapely(data: Optional[bytes], transform: Optional[osr.CoordinateTransformation],
               source: SourceData, what: str) -> Optional[BaseGeometry]:
    """A feature's geometry (its WKB, as read) in the working CRS, or None (counted) where it is missing,
    unreadable or has a coordinate that is not a finite number (NaN, infinite: ``{what}_nonfinite_dropped``)."""
    if data is None:
        source.count(f"{what}_empty_skipped")
        return None
    if not wkb_is_finite(data):
        source.count(f"{what}_nonfinite_dropped")
        return None
    try:
        geometry = ogr.CreateGeometryFromWkb(data)
        if geometry.IsEmpty():
            source.count(f"{what}_empty_skipped")
            return None
        if transform is not None:
            geometry.Transform(transform)
        out = bytes(geometry.ExportToWkb(ogr.wkbNDR))
        if not wkb_is_finite(out):
            source.count(f"{what}_unreadable_skipped")   # finite coordinates the transformation cannot map
            return None
        return wkb.loads(out)
    except (RuntimeError, ValueError, ShapelyError, TypeError):
        source.count(f"{what}_unreadable_skipped")
        return None


def field_index(layer: ogr.Layer, *names: str) -> Dict[str, int]:
    definition = layer.GetLayerDefn()
    found = {}
    for i in range(definition.GetFieldCount()):
        name = definition.GetFieldDefn(i).GetName()
        if name.lower() in names:
            found[name.lower()] = i
    return found


def in_degrees(x0: float, x1: float, y0: float, y1: float) -> bool:
    """Whether an envelope can be one of longitudes and latitudes (in either axis order)."""
    return all(math.isfinite(v) and abs(v) <= 180.0 for v in (x0, x1, y0, y1)) and min(
        max(abs(x0), abs(x1)), max(abs(y0), abs(y1))) <= 90.0


def finite_extent(layer: ogr.Layer, geographic: bool = False) -> Tuple[float, float, float, float]:
    """(min x, max x, min y, max y) of the layer's features whose coordinates are all finite numbers (the
    layer's own extent, where a NaN or infinite vertex spoils it); ``geographic``: also only features whose
    coordinates can be degrees (one vertex at 1e10 in a lon/lat layer spoils its extent as well)."""
    low, high = [math.inf, math.inf], [-math.inf, -math.inf]
    layer.ResetReading()
    geometries = 0
    for feature in layer:
        geometry = feature.GetGeometryRef()
        if geometry is None or geometry.IsEmpty():
            continue
        geometries += 1
        if not wkb_is_finite(bytes(geometry.ExportToWkb(ogr.wkbNDR))):
            continue
        x0, x1, y0, y1 = geometry.GetEnvelope()
        if geographic and not in_degrees(x0, x1, y0, y1):
            continue
        low, high = [min(low[0], x0), min(low[1], y0)], [max(high[0], x1), max(high[1], y1)]
    layer.ResetReading()
    if not geometries:
        raise InputError(f"layer {layer.GetName()!r} is empty: it has no feature with a geometry")
    if not math.isfinite(low[0]):
        raise InputError(f"layer {layer.GetName()!r} has no feature whose coordinates are all finite numbers")
    return low[0], high[0], low[1], high[1]

LINE_TYPES = (ogr.wkbLineString, ogr.wkbMultiLineString)
POLYGON_TYPES = (ogr.wkbPolygon, ogr.wkbMultiPolygon)


def layer_roles(layer: ogr.Layer) -> List[str]:
    """'roads' for a line layer, 'polygons' for a polygon layer; a layer that declares no single geometry
    type (GeoJSON mixing LineString and MultiLineString, say) takes the roles of the geometries its
    features hold."""
    kind = ogr.GT_Flatten(layer.GetGeomType())
    if kind in LINE_TYPES:
        return ["roads"]
    if kind in POLYGON_TYPES:
        return ["polygons"]
    if kind not in (ogr.wkbUnknown, ogr.wkbGeometryCollection):
        return []
    found = set()
    layer.ResetReading()
    for feature in layer:
        geometry = feature.GetGeometryRef()
        if geometry is not None:
            found.add(ogr.GT_Flatten(geometry.GetGeometryType()))
    layer.ResetReading()
    return [role for role, types in (("roads", LINE_TYPES), ("polygons", POLYGON_TYPES)) if found & set(types)]


@contextmanager
def quiet_geometry_messages() -> Iterator[None]:
    """Silence GDAL warnings and GEOS log lines about the broken geometries that are counted instead."""
    geos_log = logging.getLogger("shapely.geos")
    level = geos_log.level
    geos_log.setLevel(logging.CRITICAL)
    gdal.PushErrorHandler(_quiet_gdal_handler)
    try:
        yield
    finally:
        gdal.PopErrorHandler()
        geos_log.setLevel(level)


def gdal_call(path: str, function, *args, **kwargs):
    """``function(*args, **kwargs)``, with GDAL's error on reading ``path`` (a truncated or corrupt file)
    raised as the InputError naming it (the OSM driver's unsorted-file error is left for ``read_sources``,
    also where GDAL only reported it to the error handler)."""
    del _osm_unsorted_seen[:]
    try:
        result = function(*args, **kwargs)
    except RuntimeError as err:
        if OSM_UNSORTED in str(err):
            raise
        if _osm_unsorted_seen:
            raise RuntimeError(f"{path}: {_osm_unsorted_seen[0]}") from err
        raise InputError(f"{path}: GDAL cannot read it: {err} (a truncated or corrupt file?)") from err
    if _osm_unsorted_seen:                            # the layer ended early, without an exception
        raise RuntimeError(f"{path}: {_osm_unsorted_seen[0]}")
    return result


def reader_is_osm(layer: ogr.Layer) -> bool:
    """True for the OSM driver's multipolygons layer (it has the OSM column set)."""
    return bool(field_index(layer, "osm_way_id", "other_tags"))
