"""Stage 1: read roads, buildings, land use (or given blocks) from OGR sources into the working CRS.

Any OGR vector source works: OSM ``.pbf/.osm(.gz/.bz2)`` through GDAL's OSM driver, GeoJSON, FlatGeobuf,
GeoPackage, Shapefile (gzip files are read in place, bzip2 ones unpacked to a temporary file first). A source may name one layer as ``PATH|layername=NAME`` (the QGIS convention).
Layers take their role from their geometry: lines are roads, polygons are buildings (or blocks, where the
user passes them as blocks). OSM files give roads (``lines`` with a ``highway`` tag), buildings and the
land use that marks blocks as known to be empty (parks, water).
"""

from __future__ import annotations

import bz2
import logging
import math
import os
import re
import shutil
import struct
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import gdal, ogr, osr
from shapely import wkb
from shapely.errors import ShapelyError
from shapely.geometry import LineString, MultiLineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.validation import make_valid

from . import crs as crsmod
from .errors import InputError
from .ogr_columns import feature_rows

gdal.UseExceptions()
ogr.UseExceptions()

#: OSM highway classes whose centrelines bound city blocks (data-stats.md, sec. "Method").
DEFAULT_ROAD_CLASSES: Tuple[str, ...] = (
    "motorway", "motorway_link", "trunk", "trunk_link", "primary", "primary_link", "secondary",
    "secondary_link", "tertiary", "tertiary_link", "unclassified", "residential", "living_street", "road",
)
#: Storey height used where only ``building:levels`` is tagged, in metres.
STOREY_HEIGHT_M = 3.0
#: Land use that makes an empty block known to be empty rather than unmapped.
GREEN_TAGS = {
    "leisure": {"park", "garden", "pitch", "golf_course", "playground", "recreation_ground", "nature_reserve",
                "sports_centre", "stadium", "common"},
    "landuse": {"grass", "forest", "meadow", "cemetery", "recreation_ground", "village_green", "allotments",
                "farmland", "orchard", "vineyard", "railway", "quarry", "brownfield", "greenfield"},
    "natural": {"wood", "scrub", "grassland", "heath", "wetland", "beach", "bare_rock"},
    "amenity": {"parking", "grave_yard"},
}
WATER_TAGS = {"natural": {"water", "bay"}, "landuse": {"reservoir", "basin"}}

#: what GDAL's OSM driver says of a file whose nodes are not sorted by id (its fast node index needs them
#: sorted, as osmium sort leaves them; some extracts are not): such a file is read again with the
#: driver's slower general index (open option USE_CUSTOM_INDEXING=NO)
OSM_UNSORTED = "Non increasing node id"
OSM_GENERAL_INDEX = ("USE_CUSTOM_INDEXING=NO",)

#: attribute names (lower case) that the polygon reader looks at
POLYGON_FIELDS = ("building", "other_tags", "osm_id", "osm_way_id", "height", "building:height", "building:levels",
                  "building_levels", "levels", "leisure", "landuse", "natural", "amenity")

_TAG_PATTERN = re.compile(r'"((?:[^"\\]|\\.)*)"=>"((?:[^"\\]|\\.)*)"')
_NUMBER = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|meters|metres|ft|feet|')?\s*$", re.IGNORECASE)
_FEET_INCHES = re.compile(r"^\s*([0-9]+)\s*'\s*([0-9]+(?:\.[0-9]+)?)\s*\"\s*$")


@dataclass
class SourceData:
    """Everything read from the sources, in the working CRS (metres)."""

    road_wkb: List[bytes] = field(default_factory=list)  # 2-D little-endian WKB LineStrings
    buildings: List[Polygon] = field(default_factory=list)
    building_source_ids: List[str] = field(default_factory=list)
    heights: List[float] = field(default_factory=list)
    height_sources: List[str] = field(default_factory=list)
    green: List[Polygon] = field(default_factory=list)
    water: List[Polygon] = field(default_factory=list)
    blocks: List[Polygon] = field(default_factory=list)
    source_crs: str = ""
    working_crs: str = ""
    files: List[str] = field(default_factory=list)
    report: Dict[str, int] = field(default_factory=dict)

    def count(self, key: str, n: int = 1) -> None:
        self.report[key] = self.report.get(key, 0) + n

    def roads(self) -> Optional[MultiLineString]:
        """All road centrelines as one MultiLineString, or None when there are none."""
        if not self.road_wkb:
            return None
        header = b"\x01" + struct.pack("<II", 5, len(self.road_wkb))
        return wkb.loads(header + b"".join(self.road_wkb))


@dataclass(frozen=True)
class ReadOptions:
    """What to read; every field has a documented default."""

    road_classes: Tuple[str, ...] = DEFAULT_ROAD_CLASSES
    bbox_lonlat: Optional[Tuple[float, float, float, float]] = None
    assume_crs: Optional[str] = None
    drop_tunnels: bool = True


def parse_other_tags(text: Optional[str]) -> Dict[str, str]:
    """The OSM driver's ``other_tags`` hstore text as a dict."""
    if not text:
        return {}
    return {k.replace('\\"', '"'): v.replace('\\"', '"') for k, v in _TAG_PATTERN.findall(text)}


def parse_length_m(text: Optional[str]) -> Optional[float]:
    """A length tag ('7', '7.5 m', '7,5', "23'", "12'6\"", '40 ft') in metres, or None."""
    if text is None:
        return None
    text = str(text).strip()
    match = _FEET_INCHES.match(text)
    if match:
        value = float(match.group(1)) * 0.3048 + float(match.group(2)) * 0.0254
    else:
        match = _NUMBER.match(text)
        if not match:
            return None
        value = float(match.group(1).replace(",", "."))
        if (match.group(2) or "").lower() in ("ft", "feet", "'"):
            value *= 0.3048
    return value if 0.0 < value < 1000.0 else None


def building_height(tags: Dict[str, str]) -> Tuple[float, str]:
    """Height in metres and where it came from: ``height``, ``building:height``, ``levels`` or ``missing``."""
    for key in ("height", "building:height"):
        value = parse_length_m(tags.get(key))
        if value is not None:
            return value, key
    levels = parse_length_m(tags.get("building:levels") or tags.get("levels") or tags.get("building_levels"))
    if levels is not None and levels <= 200:
        return levels * STOREY_HEIGHT_M, "levels"
    return math.nan, "missing"


def split_uri(uri: str) -> Tuple[str, Optional[str]]:
    """'PATH|layername=NAME' into its path and layer name."""
    path, _, rest = uri.partition("|")
    layer = None
    for part in rest.split("|"):
        key, _, value = part.partition("=")
        if key.strip().lower() == "layername" and value:
            layer = value.strip()
    return path, layer


def gdal_path(path: str, scratch: str) -> str:
    """A path GDAL can open: gzip read in place (/vsigzip/), bzip2 unpacked into ``scratch`` first."""
    if path.endswith(".gz"):
        return "/vsigzip/" + os.path.abspath(path)
    if path.endswith(".bz2"):
        unpacked = os.path.join(scratch, os.path.basename(path)[:-4])
        with bz2.open(path, "rb") as packed, open(unpacked, "wb") as out:
            shutil.copyfileobj(packed, out, 1 << 20)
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


def _explode(geometry: BaseGeometry, kind: type) -> Iterator[BaseGeometry]:
    if isinstance(geometry, kind):
        yield geometry
    elif hasattr(geometry, "geoms"):
        for part in geometry.geoms:
            yield from _explode(part, kind)


def polygons_of(geometry: BaseGeometry, data: SourceData, what: str) -> List[Polygon]:
    """Valid single polygons of a geometry: invalid ones repaired (GEOS make_valid), multi-parts exploded."""
    if geometry.is_empty:
        data.count(f"{what}_empty_skipped")
        return []
    if not geometry.is_valid:
        geometry = make_valid(geometry)
        data.count(f"{what}_invalid_repaired")
    parts = [p for p in _explode(geometry, Polygon) if not p.is_empty and p.area > 0.0]
    if len(parts) > 1:
        data.count(f"{what}_multipart_exploded")
    return parts


def to_shapely(data: Optional[bytes], transform: Optional[osr.CoordinateTransformation],
               source: SourceData, what: str) -> Optional[BaseGeometry]:
    """A feature's geometry (its WKB, as read) in the working CRS, or None (counted) where it is missing or
    unreadable."""
    if data is None:
        source.count(f"{what}_empty_skipped")
        return None
    try:
        geometry = ogr.CreateGeometryFromWkb(data)
        if geometry.IsEmpty():
            source.count(f"{what}_empty_skipped")
            return None
        if transform is not None:
            geometry.Transform(transform)
        return wkb.loads(bytes(geometry.ExportToWkb()))
    except (RuntimeError, ValueError, ShapelyError, TypeError):
        source.count(f"{what}_unreadable_skipped")
        return None


def _field_index(layer: ogr.Layer, *names: str) -> Dict[str, int]:
    definition = layer.GetLayerDefn()
    found = {}
    for i in range(definition.GetFieldCount()):
        name = definition.GetFieldDefn(i).GetName()
        if name.lower() in names:
            found[name.lower()] = i
    return found


def _matches(tags: Dict[str, Optional[str]], table: Dict[str, set]) -> bool:
    return any(tags.get(key) in values for key, values in table.items())


def is_tunnel(tunnel: Optional[str], other_tags: Optional[str]) -> bool:
    """True for a road in a tunnel (``tunnel`` set and not 'no', directly or in OSM ``other_tags``)."""
    if tunnel is None and other_tags and '"tunnel"' in other_tags:
        tunnel = parse_other_tags(other_tags).get("tunnel")
    return tunnel not in (None, "", "no")


def polygon_role(values: Dict[str, Optional[str]], has_building_field: bool) -> Optional[str]:
    """'building', 'water', 'green' or None (ignored) for a polygon with these attribute values.

    Without a ``building`` attribute every polygon is a building; with one, only those where it is set
    and not 'no'. The others count as land use where their OSM tags say water or green.
    """
    if not has_building_field or values.get("building") not in (None, "", "no"):
        return "building"
    if _matches(values, WATER_TAGS):
        return "water"
    return "green" if _matches(values, GREEN_TAGS) else None


def building_tags(values: Dict[str, Optional[str]]) -> Dict[str, str]:
    """Attribute values as tags, with OSM ``other_tags`` unpacked where it may hold a height."""
    tags = {k: str(v) for k, v in values.items() if v is not None and k != "other_tags"}
    raw = values.get("other_tags")
    if raw and ("height" in raw or "levels" in raw):
        tags.update(parse_other_tags(raw))
    return tags


def add_building(data: SourceData, geometry: BaseGeometry, tags: Dict[str, str], source_id: str) -> None:
    """Append a building (each part of a multi-part one) with its height from the tags."""
    height, height_source = building_height(tags)
    for part in polygons_of(geometry, data, "buildings"):
        data.buildings.append(part)
        data.building_source_ids.append(source_id)
        data.heights.append(height)
        data.height_sources.append(height_source)


def add_landuse(data: SourceData, geometry: BaseGeometry, role: str) -> None:
    getattr(data, role).extend(polygons_of(geometry, data, "landuse"))


def add_road(data: SourceData, geometry: BaseGeometry) -> None:
    """Append every line part of a road geometry (shapely) as 2-D WKB."""
    for line in _explode(geometry, LineString):
        if line.length > 0.0:
            data.road_wkb.append(LineString(np.asarray(line.coords)[:, :2]).wkb if line.has_z else line.wkb)


class _Reader:
    """Reads every source into one SourceData, transforming to one working CRS."""

    def __init__(self, options: ReadOptions) -> None:
        self.options = options
        self.data = SourceData()
        self.working: Optional[osr.SpatialReference] = None

    def transform_for(self, srs: osr.SpatialReference) -> Optional[osr.CoordinateTransformation]:
        if self.working is None:
            raise RuntimeError("choose_crs must run before any layer is read")
        if srs.IsSame(self.working):
            return None
        return osr.CoordinateTransformation(srs, self.working)

    def set_filter(self, layer: ogr.Layer, srs: osr.SpatialReference) -> None:
        if self.options.bbox_lonlat is None:
            layer.SetSpatialFilter(None)
            return
        lon0, lat0, lon1, lat1 = self.options.bbox_lonlat
        to_layer = osr.CoordinateTransformation(crsmod.srs_from_user("EPSG:4326"), srs)
        xs, ys = [], []
        for lon, lat in ((lon0, lat0), (lon0, lat1), (lon1, lat0), (lon1, lat1)):
            x, y, _ = to_layer.TransformPoint(lon, lat)
            xs.append(x)
            ys.append(y)
        layer.SetSpatialFilterRect(min(xs), min(ys), max(xs), max(ys))

    def choose_crs(self, layers: Sequence[Tuple[ogr.Layer, osr.SpatialReference]]) -> None:
        """The working CRS from the first layer's CRS and the centre of the data (or of the bbox)."""
        layer, srs = layers[0]
        self.data.source_crs = crsmod.describe(srs)
        if self.options.bbox_lonlat is not None:
            lon0, lat0, lon1, lat1 = self.options.bbox_lonlat
            to_source = osr.CoordinateTransformation(crsmod.srs_from_user("EPSG:4326"), srs)
            x, y, _ = to_source.TransformPoint((lon0 + lon1) / 2.0, (lat0 + lat1) / 2.0)
        else:
            try:
                x0, x1, y0, y1 = layer.GetExtent()
            except RuntimeError as err:
                raise InputError(f"layer {layer.GetName()!r} is empty: it has no extent ({err})") from err
            x, y = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        self.working = crsmod.choose_working_crs(srs, (x, y))
        self.data.working_crs = crsmod.describe(self.working)

    def read_roads(self, layer: ogr.Layer, srs: osr.SpatialReference) -> None:
        fields = _field_index(layer, "highway", "other_tags", "tunnel")
        transform = self.transform_for(srs)
        self.set_filter(layer, srs)
        if "highway" in fields:
            classes = ", ".join("'" + c.replace("'", "''") + "'" for c in self.options.road_classes)
            layer.SetAttributeFilter(f"highway IN ({classes})")
        layer.ResetReading()
        tags_i, tunnel_i = fields.get("other_tags"), fields.get("tunnel")
        check_tunnels = self.options.drop_tunnels and (tags_i is not None or tunnel_i is not None)
        out = self.data.road_wkb
        for feature in layer:
            if check_tunnels and is_tunnel(feature.GetField(tunnel_i) if tunnel_i is not None else None,
                                           feature.GetField(tags_i) if tags_i is not None else None):
                self.data.count("roads_tunnel_skipped")
                continue
            geometry = feature.GetGeometryRef()
            if geometry is None or geometry.IsEmpty():
                self.data.count("roads_empty_skipped")
                continue
            if transform is not None:
                geometry = geometry.Clone()
                if geometry.Transform(transform) != 0:
                    self.data.count("roads_unreadable_skipped")
                    continue
            flat = ogr.GT_Flatten(geometry.GetGeometryType())
            parts = [geometry] if flat == ogr.wkbLineString else \
                [geometry.GetGeometryRef(i) for i in range(geometry.GetGeometryCount())] \
                if flat == ogr.wkbMultiLineString else []
            for part in parts:
                if part.GetPointCount() >= 2:
                    if part.GetCoordinateDimension() != 2:
                        part = part.Clone()
                        part.FlattenTo2D()
                    out.append(bytes(part.ExportToWkb(ogr.wkbNDR)))

    def read_polygons(self, layer: ogr.Layer, srs: osr.SpatialReference, osm: bool, as_blocks: bool) -> None:
        fields = _field_index(layer, *POLYGON_FIELDS)
        definition = layer.GetLayerDefn()
        names = {key: definition.GetFieldDefn(i).GetName() for key, i in fields.items()}
        transform = self.transform_for(srs)
        self.set_filter(layer, srs)
        if osm:
            layer.SetAttributeFilter('building IS NOT NULL OR landuse IS NOT NULL OR leisure IS NOT NULL '
                                     'OR "natural" IS NOT NULL OR amenity IS NOT NULL')
        layer.ResetReading()
        has_building_field = "building" in fields
        for values, data, fid in feature_rows(layer, names, arrow=osm):
            if as_blocks:
                geometry = to_shapely(data, transform, self.data, "blocks")
                if geometry is not None:
                    self.data.blocks.extend(polygons_of(geometry, self.data, "blocks"))
                continue
            role = polygon_role(values, has_building_field)
            if role is None:
                continue
            if role != "building":
                geometry = to_shapely(data, transform, self.data, "landuse")
                if geometry is not None:
                    add_landuse(self.data, geometry, role)
                continue
            tags = building_tags(values)
            geometry = to_shapely(data, transform, self.data, "buildings")
            if geometry is None:
                continue
            source_id = tags.get("osm_id") or (f"w{tags['osm_way_id']}" if "osm_way_id" in tags else str(fid))
            add_building(self.data, geometry, tags, source_id)


@contextmanager
def quiet_geometry_messages() -> Iterator[None]:
    """Silence GDAL warnings and GEOS log lines about the broken geometries that are counted instead."""
    geos_log = logging.getLogger("shapely.geos")
    level = geos_log.level
    geos_log.setLevel(logging.CRITICAL)
    gdal.PushErrorHandler("CPLQuietErrorHandler")
    try:
        yield
    finally:
        gdal.PopErrorHandler()
        geos_log.setLevel(level)


def read_sources(sources: Sequence[str], blocks: Optional[str] = None,
                 options: ReadOptions = ReadOptions()) -> SourceData:
    """Read roads and buildings from ``sources`` (and blocks from ``blocks``) into the working CRS; an OSM
    file whose nodes are not sorted by id is read again with the OSM driver's general index."""
    try:
        with quiet_geometry_messages(), tempfile.TemporaryDirectory(prefix="coho-") as scratch:
            return _read_all(sources, blocks, options, scratch)
    except (InputError, RuntimeError) as err:
        if OSM_UNSORTED not in str(err):
            raise
    with quiet_geometry_messages(), tempfile.TemporaryDirectory(prefix="coho-") as scratch:
        return _read_all(sources, blocks, options, scratch, OSM_GENERAL_INDEX)


def _read_all(sources: Sequence[str], blocks: Optional[str], options: ReadOptions, scratch: str,
              osm_options: Sequence[str] = ()) -> SourceData:
    if not sources and blocks is None:
        raise InputError("no input: give at least one road or building source")
    reader = _Reader(options)
    opened = []  # keep datasets alive while their layers are read
    plan: List[Tuple[str, ogr.Layer, osr.SpatialReference, str, bool]] = []
    for uri, as_blocks in [(s, False) for s in sources] + ([(blocks, True)] if blocks else []):
        dataset, layers = open_vector(uri, scratch, osm_options)
        opened.append(dataset)
        osm = is_osm(dataset)
        reader.data.files.append(split_uri(uri)[0])
        for layer in layers:
            kind = ogr.GT_Flatten(layer.GetGeomType())
            if osm:
                role = {"lines": "roads", "multipolygons": "polygons"}.get(layer.GetName())
            elif kind in (ogr.wkbLineString, ogr.wkbMultiLineString):
                role = "roads"
            elif kind in (ogr.wkbPolygon, ogr.wkbMultiPolygon):
                role = "polygons"
            else:
                role = None
            if as_blocks and role != "polygons":
                continue
            if role is not None:
                plan.append((uri, layer, layer_srs(layer, uri, options), role, as_blocks))
    if not plan:
        raise InputError(f"{', '.join(list(sources) + ([blocks] if blocks else []))}: no line or polygon layer found")
    if options.road_classes == ():
        raise InputError("no road classes chosen: give at least one highway class")
    reader.choose_crs([(layer, srs) for _, layer, srs, _, _ in plan])
    for uri, layer, srs, role, as_blocks in plan:
        if role == "roads":
            reader.read_roads(layer, srs)
        else:
            reader.read_polygons(layer, srs, osm=layer.GetName() == "multipolygons" and reader_is_osm(layer),
                                 as_blocks=as_blocks)
    del opened
    return reader.data


def reader_is_osm(layer: ogr.Layer) -> bool:
    """True for the OSM driver's multipolygons layer (it has the OSM column set)."""
    return bool(_field_index(layer, "osm_way_id", "other_tags"))

