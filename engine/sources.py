"""Stage 1: read roads, buildings, land use (or given blocks) from OGR sources into the working CRS.

Any OGR vector source works: OSM ``.pbf/.osm(.gz/.bz2)`` through GDAL's OSM driver, GeoJSON, FlatGeobuf,
GeoPackage, Shapefile (gzip files are read in place, bzip2 ones unpacked to a temporary file first). A source may name one layer as ``PATH|layername=NAME`` (the QGIS convention).
Layers take their role from their geometry: lines are roads, polygons are buildings (or blocks, where the
user passes them as blocks). OSM files give roads (``lines`` with a ``highway`` tag), buildings and the
land use that marks blocks as known to be empty (parks, water).

Every building keeps its tagged levels (``tagged_levels``) and its input feature's attributes as JSON text
(``attributes_json``; OSM: the fields that are set, then ``other_tags`` unpacked). Features far from the
main data are left out (``find_strays``, ``drop_strays``), and the working CRS is chosen where the main
data is (docs/city-graph.md, "Stray features").
"""

from __future__ import annotations

import bz2
import json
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
#: Stray features (``find_strays``): the edge of the cells, in km, that link the data's vertices into
#: groups; a feature within this distance of the main data always belongs to it, one more than
#: 2 x sqrt(3) times it (34.6 km) from all of it never does (give or take ``STRAY_ROUND_M``). 0: no rule.
STRAY_CELL_KM = 10.0
#: vertices are taken to the nearest ``STRAY_ROUND_M`` (in the working CRS) before the grouping
STRAY_ROUND_M = 100.0
#: the stray groups the report describes (the largest first)
STRAY_GROUPS_REPORTED = 10
#: mean earth radius (km), for the earth-centred coordinates of the stray rule and its distances
EARTH_RADIUS_KM = 6371.0088
#: an input attribute's kind in the city graph by its OGR field type (others, dates and lists among
#: them: text, as GDAL gives it)
ATTRIBUTE_KINDS = {ogr.OFTInteger: "int", ogr.OFTInteger64: "int64", ogr.OFTReal: "real"}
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
#: set (one entry) when GDAL reported an unsorted OSM file while ``quiet_geometry_messages`` was on: the OSM
#: driver may then raise an exception without that message, or end a layer early without raising at all
#: (conveyal-r5-history/reisterstown-via-restriction.pbf); ``_gdal_call`` looks here
_osm_unsorted_seen: List[str] = []


def _quiet_gdal_handler(error_class: int, number: int, message: str) -> None:
    """GDAL error handler that prints nothing and notes the OSM driver's unsorted-file error."""
    if OSM_UNSORTED in (message or "") and not _osm_unsorted_seen:
        _osm_unsorted_seen.append(message)

#: attribute names (lower case) that the polygon reader looks at
POLYGON_FIELDS = ("building", "other_tags", "osm_id", "osm_way_id", "height", "building:height", "building:levels",
                  "building_levels", "levels", "leisure", "landuse", "natural", "amenity")

#: one ``"key"=>"value"`` pair of the OSM driver's ``other_tags`` (a backslash escapes the next character);
#: the loops unrolled, twice as fast as ``(?:[^"\\]|\\.)*`` with the same matches (on Queens' and Helsinki's
#: 54,898 ``other_tags``)
_TAG_PATTERN = re.compile(r'"([^"\\]*(?:\\.[^"\\]*)*)"=>"([^"\\]*(?:\\.[^"\\]*)*)"')
_NUMBER = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|meters|metres|ft|feet|')?\s*$", re.IGNORECASE)
_FEET_INCHES = re.compile(r"^\s*([0-9]+)\s*'\s*([0-9]+(?:\.[0-9]+)?)\s*\"\s*$")


_UINT = {1: struct.Struct("<I"), 0: struct.Struct(">I")}


def _finite(values: Tuple[float, ...]) -> bool:
    """True when every value is a finite number (their sum is, unless it overflows: then each is checked)."""
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def _wkb_finite(data: bytes, offset: int = 0) -> Tuple[bool, int]:
    """Whether every coordinate of the WKB geometry at ``offset`` is finite, and the offset after it (ISO
    and extended WKB, 2-D to 4-D, any nesting)."""
    order = data[offset]
    uint = _UINT[1 if order == 1 else 0]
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
    report: Dict[str, object] = field(default_factory=dict)   # counts; ``stray_groups`` a list
    #: (min x, min y, max x, max y) of the roads read, in the working CRS (None: no road)
    road_extent: Optional[Tuple[float, float, float, float]] = None
    #: (file, layer name, source CRS, first, end) of the buildings each polygon layer gave (``buildings[first:end]``)
    building_layers: List[Tuple[str, str, str, int, int]] = field(default_factory=list)
    #: per building: its tagged levels (``tagged_levels``; NaN where none), also where a height is tagged
    levels: List[float] = field(default_factory=list)
    #: per building: the input feature's attributes as JSON text (``attributes_json``), or None (none read)
    building_attributes: List[Optional[str]] = field(default_factory=list)
    #: the attribute names the buildings carry, in the input's order, with their kind: "int" (32-bit),
    #: "int64", "real", "str"
    attribute_fields: Dict[str, str] = field(default_factory=dict)
    #: (kind, file, layer name, first, end) of the features each layer gave: kind one of ``FEATURE_KINDS``,
    #: the features ``getattr(data, kind)[first:end]`` (the stray rule keeps a layer whole that lies
    #: entirely away from the main data: ``find_strays``)
    layer_ranges: List[Tuple[str, str, str, int, int]] = field(default_factory=list)
    #: the buildings' outer rings (``assign.outer_rings``) where ``find_strays`` made them, for the centroids
    building_rings: Optional[object] = None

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
    stray_km: float = STRAY_CELL_KM       # the stray rule's cell (``find_strays``); 0: keep every feature


def parse_other_tags(text: Optional[str]) -> Dict[str, str]:
    """The OSM driver's ``other_tags`` hstore text as a dict."""
    if not text:
        return {}
    if "\\" not in text:
        return dict(_TAG_PATTERN.findall(text))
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
    levels = tagged_levels(tags)
    if math.isfinite(levels):
        return levels * STOREY_HEIGHT_M, "levels"
    return math.nan, "missing"


def tagged_levels(tags: Dict[str, str]) -> float:
    """The storeys tagged (``building:levels``, else ``levels``, else ``building_levels``) as a number above 0
    and at most 200, else NaN; whether or not a height is tagged too."""
    levels = parse_length_m(tags.get("building:levels") or tags.get("levels") or tags.get("building_levels"))
    return levels if levels is not None and levels <= 200 else math.nan


def attribute_value(value):
    """An attribute value as JSON holds it: text, a whole or real number, a list of them, or None; anything
    else as its text."""
    if value is None or isinstance(value, (str, int, float)):
        return value
    if isinstance(value, (list, tuple)):
        return [attribute_value(v) for v in value]
    return str(value)


def attributes_json(attributes: Dict[str, object]) -> str:
    """The input feature's attributes (name -> value, in the input's order) as one JSON object text that
    ``json.loads`` gives back exactly (text that is not valid Unicode as ``\\u`` escapes)."""
    values = {str(k): attribute_value(v) for k, v in attributes.items()}
    text = json.dumps(values, ensure_ascii=False, separators=(",", ":"))
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:                       # undecodable bytes kept by surrogateescape
        text = json.dumps(values, separators=(",", ":"))
    return text


def note_attribute_fields(data: "SourceData", fields: Sequence[Tuple[str, str]]) -> None:
    """Add (name, kind) to the attribute fields the buildings carry; a name read with two kinds is text
    (with "int" and "int64": "int64")."""
    for name, kind in fields:
        known = data.attribute_fields.get(name)
        if known is None:
            data.attribute_fields[name] = kind
        elif known != kind:
            data.attribute_fields[name] = "int64" if {known, kind} == {"int", "int64"} else "str"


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


def building_source_id(tags: Dict[str, str], feature_id) -> str:
    """A building's id in its input: the OSM id (``osm_id``, or ``w`` and ``osm_way_id`` for a closed way),
    else the feature id."""
    return tags.get("osm_id") or (f"w{tags['osm_way_id']}" if "osm_way_id" in tags else str(feature_id))


def building_tags(values: Dict[str, Optional[str]]) -> Dict[str, str]:
    """Attribute values as tags, with OSM ``other_tags`` unpacked where it may hold a height."""
    tags = {k: str(v) for k, v in values.items() if v is not None and k != "other_tags"}
    raw = values.get("other_tags")
    if raw and ("height" in raw or "levels" in raw):
        tags.update(parse_other_tags(raw))
    return tags


def add_building(data: SourceData, geometry: BaseGeometry, tags: Dict[str, str], source_id: str,
                 attributes: Optional[str] = None) -> int:
    """Append a building (each part of a multi-part one) with its height and levels from the tags and the
    input feature's attributes (``attributes_json``'s text, or None) for every part; the number of parts
    (0: nothing left to append). The caller notes the attributes' names (``note_attribute_fields``)."""
    height, height_source = building_height(tags)
    levels = tagged_levels(tags)
    parts = polygons_of(geometry, data, "buildings")
    for part in parts:
        data.buildings.append(part)
        data.building_source_ids.append(source_id)
        data.heights.append(height)
        data.height_sources.append(height_source)
        data.levels.append(levels)
        data.building_attributes.append(attributes)
    return len(parts)


def add_landuse(data: SourceData, geometry: BaseGeometry, role: str) -> None:
    getattr(data, role).extend(polygons_of(geometry, data, "landuse"))


def add_road(data: SourceData, geometry: BaseGeometry) -> None:
    """Append every line part of a road geometry (shapely) as 2-D WKB."""
    for line in _explode(geometry, LineString):
        if line.length > 0.0:
            data.road_wkb.append(LineString(np.asarray(line.coords)[:, :2]).wkb if line.has_z else line.wkb)


@dataclass
class Strays:
    """What ``find_strays`` found: per kind of ``FEATURE_KINDS`` a bool per feature (True: stray), the
    centre of the main data (lon, lat; None without data) and the groups of strays, the largest first."""

    masks: Dict[str, np.ndarray]
    centre_lonlat: Optional[Tuple[float, float]] = None
    groups: List[Dict[str, float]] = field(default_factory=list)   # features, lon, lat, km (to the centre)

    @property
    def count(self) -> int:
        return int(sum(int(m.sum()) for m in self.masks.values()))


def _feature_vertices(data: SourceData) -> Tuple[np.ndarray, np.ndarray, Dict[str, int]]:
    """Every vertex of every feature (roads' lines, the polygons' outer rings) as (n, 2) in the working CRS,
    the number of its feature counted over ``FEATURE_KINDS`` in turn, and where each kind's numbers start."""
    from .assign import outer_rings
    parts, owners, starts, number = [], [], {}, 0
    for kind in FEATURE_KINDS:
        items = getattr(data, kind)
        starts[kind] = number
        if not items:
            continue
        if kind == "road_wkb":
            counts = np.array([(len(line) - 9) // 16 for line in items], dtype=np.int64)
            xy = np.frombuffer(b"".join(line[9:9 + 16 * c] for line, c in zip(items, counts)), "<f8").reshape(-1, 2)
        else:
            rings = outer_rings(items)
            counts, xy = rings.counts, rings.xy
            if kind == "buildings":
                data.building_rings = rings
        parts.append(xy)
        owners.append(np.repeat(np.arange(number, number + len(items)), counts))
        number += len(items)
    starts["end"] = number
    if not parts:
        return np.zeros((0, 2)), np.zeros(0, np.int64), starts
    return np.concatenate(parts), np.concatenate(owners), starts


def _unique_rows(values: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The distinct rows of an (n, d) integer array (sorted) and each row's index among them; one integer
    key a row where the ranges allow (much faster than ``np.unique(axis=0)``)."""
    if len(values) == 0:
        return values.reshape(0, values.shape[1]), np.zeros(0, np.int64)
    low = values.min(0)
    span = values.max(0) - low + 1
    if np.prod(span.astype(float)) < 2.0 ** 62:
        key = np.zeros(len(values), np.int64)
        for k in range(values.shape[1]):
            key = key * span[k] + (values[:, k] - low[k])
        distinct, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        return values[first], inverse.reshape(-1)
    rows, inverse = np.unique(values, axis=0, return_inverse=True)
    return rows, inverse.reshape(-1)


def _earth_xyz(lonlat: np.ndarray) -> np.ndarray:
    """(n, 3) earth-centred coordinates in km of (lon, lat) in degrees, on a sphere."""
    lon, lat = np.radians(lonlat[:, 0]), np.radians(lonlat[:, 1])
    return EARTH_RADIUS_KM * np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def _lonlat_of_xyz(xyz: np.ndarray) -> Tuple[float, float]:
    """(lon, lat) in degrees of the direction of the mean of earth-centred points."""
    x, y, z = xyz.mean(0)
    return float(np.degrees(np.arctan2(y, x))), float(np.degrees(np.arctan2(z, np.hypot(x, y))))


def _to_lonlat(xy: np.ndarray, crs: str) -> np.ndarray:
    """(n, 2) lon, lat of points in ``crs``; NaN where the transformation fails (everywhere where there is
    none)."""
    try:
        to_wgs84 = osr.CoordinateTransformation(crsmod.srs_from_user(crs), crsmod.srs_from_user("EPSG:4326"))
    except (RuntimeError, InputError):
        return np.full((len(xy), 2), np.nan)
    try:
        out = np.array(to_wgs84.TransformPoints(xy.tolist()), dtype=float).reshape(-1, 3)[:, :2]
    except RuntimeError:                            # one point the transformation cannot map: one at a time
        out = np.full((len(xy), 2), np.nan)
        for i, (x, y) in enumerate(xy.tolist()):
            try:
                out[i] = to_wgs84.TransformPoint(x, y)[:2]
            except RuntimeError:
                pass
    out[~np.isfinite(out).all(1)] = np.nan
    return out


def find_strays(data: SourceData, cell_km: float = STRAY_CELL_KM) -> Strays:
    """The features that lie far from the main data (docs/city-graph.md, "Stray features").

    Every vertex of every road line and of every polygon's outer ring (buildings, land use, blocks), taken
    to the nearest ``STRAY_ROUND_M`` in the working CRS, goes on the earth (WGS 84 longitude and latitude
    on a sphere, so the rule holds anywhere, whatever the working CRS) into a cube of a grid of
    ``cell_km`` cubes in earth-centred coordinates; cubes that touch (26 neighbours) form groups. Each
    feature counts for the group of its first vertex; the group with the most features is the main data.
    A feature with a vertex outside the main group is stray, unless every feature of its layer (of any kind:
    ``SourceData.layer_ranges``) is: a layer that lies wholly elsewhere is a layer in another CRS than it
    declares, or of another place, and stays whole for the checks that refuse it. So a
    feature within ``cell_km`` of the main data is never stray, one more than 2 sqrt(3) ``cell_km`` from all
    of it always is."""
    xy, owner, starts = _feature_vertices(data)
    n = starts["end"]
    masks = {kind: np.zeros(len(getattr(data, kind)), dtype=bool) for kind in FEATURE_KINDS}
    if n == 0 or cell_km <= 0:
        return Strays(masks)
    rounded, point_of = _unique_rows(np.round(xy / STRAY_ROUND_M).astype(np.int64))
    xyz = _earth_xyz(_to_lonlat(rounded * STRAY_ROUND_M, data.working_crs))
    mapped = np.isfinite(xyz).all(1)
    if not mapped.any():                                           # no longitude and latitude: no rule
        return Strays(masks)
    cubes, cube_of = _unique_rows(np.floor(xyz[mapped] / cell_km).astype(np.int64))
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree
    pairs = cKDTree(cubes).query_pairs(1.0, p=np.inf, output_type="ndarray") if len(cubes) > 1 \
        else np.zeros((0, 2), np.int64)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(cubes), len(cubes)))
    n_groups, group_of_cube = connected_components(graph, directed=False)
    group = np.full(len(rounded), n_groups, dtype=np.int64)    # a point that cannot be mapped: a group alone
    group[mapped] = group_of_cube[cube_of]
    vertex_group = group[point_of]
    has_vertex = np.bincount(owner, minlength=n) > 0
    first = np.searchsorted(owner, np.arange(n))                 # owners ascend: each feature's first vertex
    feature_group = np.where(has_vertex, vertex_group[np.minimum(first, len(owner) - 1)], -1)
    sizes = np.bincount(feature_group[feature_group >= 0], minlength=n_groups + 1)
    main = int(np.argmax(sizes[:n_groups])) if n_groups else 0
    outside = np.bincount(owner, vertex_group != main, minlength=n) > 0
    layers: Dict[Tuple[str, str], List[slice]] = {}
    for kind, path, layer, start, end in data.layer_ranges:
        layers.setdefault((path, layer), []).append(slice(starts[kind] + start, starts[kind] + end))
    for spans in layers.values():                                  # a layer wholly elsewhere stays whole
        if all(outside[span].all() for span in spans):
            for span in spans:
                outside[span] = False
    for kind in FEATURE_KINDS:
        masks[kind] = outside[starts[kind]:starts[kind] + len(getattr(data, kind))].copy()
    in_main = group == main
    centre = _lonlat_of_xyz(xyz[in_main]) if in_main.any() else None
    groups = []
    if outside.any() and centre is not None:
        centre_xyz = _earth_xyz(np.array([centre]))[0]
        stray_vertex = outside[owner] & (vertex_group != main)
        for g in np.unique(vertex_group[stray_vertex]):
            members = np.unique(owner[stray_vertex & (vertex_group == g)])
            points = np.unique(point_of[stray_vertex & (vertex_group == g)])
            points = points[mapped[points]]
            where = _lonlat_of_xyz(xyz[points]) if len(points) else (math.nan, math.nan)
            angle = math.acos(float(np.clip(np.dot(_earth_xyz(np.array([where]))[0], centre_xyz)
                                            / EARTH_RADIUS_KM ** 2, -1.0, 1.0))) if len(points) else math.nan
            groups.append({"features": int(len(members)), "lon": round(where[0], 4), "lat": round(where[1], 4),
                           "km": round(EARTH_RADIUS_KM * angle, 1)})
        groups.sort(key=lambda g: (-g["features"], g["km"] if g["km"] == g["km"] else math.inf))
    return Strays(masks, centre, groups)


def drop_strays(data: SourceData, strays: Strays) -> None:
    """Leave the stray features out of ``data`` (every per-feature list, the layers' ranges, the roads'
    extent) and report them: ``{roads,buildings,landuse,blocks}_stray_dropped``, ``stray_features_dropped``
    and ``stray_groups`` (up to ``STRAY_GROUPS_REPORTED``: features, lon, lat, km from the main data's centre)."""
    if not strays.count:
        return
    per_building = ("buildings", "building_source_ids", "heights", "height_sources", "levels", "building_attributes")
    for kind in FEATURE_KINDS:
        mask = strays.masks[kind]
        if not mask.any():
            continue
        keep = ~mask
        lists = per_building if kind == "buildings" else (kind,)
        for name in lists:
            values = getattr(data, name)
            if len(values) == len(keep):
                setattr(data, name, [v for v, k in zip(values, keep) if k])
        kept_before = np.concatenate([[0], np.cumsum(keep)])
        data.layer_ranges = [(k, f, layer, int(kept_before[a]), int(kept_before[b])) if k == kind
                             else (k, f, layer, a, b) for k, f, layer, a, b in data.layer_ranges]
        if kind == "buildings":
            data.building_layers = [(f, layer, crs, int(kept_before[a]), int(kept_before[b]))
                                    for f, layer, crs, a, b in data.building_layers]
            rings = data.building_rings
            if rings is not None and len(rings.counts) == len(keep):
                from .geometry import Rings
                data.building_rings = Rings(xy=rings.xy[np.repeat(keep, rings.counts)],
                                            offsets=np.concatenate([[0], np.cumsum(rings.counts[keep])]))
            present: set = set()                         # the attribute names only strays held go too
            for text in data.building_attributes:
                if text is not None:
                    present.update(json.loads(text))
            data.attribute_fields = {n: k for n, k in data.attribute_fields.items() if n in present}
        data.count(f"{STRAY_WORDS[kind]}_stray_dropped", int(mask.sum()))
    data.layer_ranges = [r for r in data.layer_ranges if r[4] > r[3]]
    data.building_layers = [r for r in data.building_layers if r[4] > r[3]]
    if strays.masks["road_wkb"].any():
        data.road_extent = None
        if data.road_wkb:
            xy = np.frombuffer(b"".join(line[9:] for line in data.road_wkb), "<f8").reshape(-1, 2)
            low, high = xy.min(0), xy.max(0)
            data.road_extent = (float(low[0]), float(low[1]), float(high[0]), float(high[1]))
    data.count("stray_features_dropped", strays.count)
    data.report["stray_groups"] = strays.groups[:STRAY_GROUPS_REPORTED]
    if strays.centre_lonlat is not None:
        data.report["main_data_centre"] = [round(v, 4) for v in strays.centre_lonlat]


class _Reader:
    """Reads every source into one SourceData, transforming to one working CRS."""

    def __init__(self, options: ReadOptions, centre_lonlat: Optional[Tuple[float, float]] = None) -> None:
        self.options = options
        self.data = SourceData()
        self.working: Optional[osr.SpatialReference] = None
        self.current_file = ""
        #: where the main data is (``find_strays``): the working CRS is chosen there, not at the extent's centre
        self.centre_lonlat = centre_lonlat
        self.first_srs: Optional[osr.SpatialReference] = None

    def working_crs_at(self, lon: float, lat: float) -> osr.SpatialReference:
        """The working CRS that data centred on (lon, lat) gets (the first layer's CRS decides)."""
        to_source = osr.CoordinateTransformation(crsmod.srs_from_user("EPSG:4326"), self.first_srs)
        x, y, _ = to_source.TransformPoint(lon, lat)
        return crsmod.choose_working_crs(self.first_srs, (x, y))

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
        self.first_srs = srs
        if self.options.bbox_lonlat is None and self.centre_lonlat is not None:
            self.working = self.working_crs_at(*self.centre_lonlat)
            self.data.working_crs = crsmod.describe(self.working)
            return
        if self.options.bbox_lonlat is not None:
            lon0, lat0, lon1, lat1 = self.options.bbox_lonlat
            to_source = osr.CoordinateTransformation(crsmod.srs_from_user("EPSG:4326"), srs)
            x, y, _ = to_source.TransformPoint((lon0 + lon1) / 2.0, (lat0 + lat1) / 2.0)
        else:
            try:
                extent = layer.GetExtent(can_return_null=True)
            except RuntimeError as err:
                raise InputError(f"layer {layer.GetName()!r} is empty: it has no extent ({err})") from err
            # None: no extent without reading the features (an OSM file whose header has no bounding box,
            # e.g. Columbus, Reisterstown), where GetExtent() gives uninitialised numbers near 0 (a UTM zone
            # at 0 degrees east)
            x0, x1, y0, y1 = extent if extent is not None else finite_extent(layer)
            if not all(map(math.isfinite, (x0, x1, y0, y1))):
                x0, x1, y0, y1 = finite_extent(layer)
            if srs is not None and srs.IsGeographic() and not in_degrees(x0, x1, y0, y1):
                x0, x1, y0, y1 = finite_extent(layer, geographic=True)
            x, y = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        self.working = crsmod.choose_working_crs(srs, (x, y))
        self.data.working_crs = crsmod.describe(self.working)

    def read_roads(self, layer: ogr.Layer, srs: osr.SpatialReference) -> None:
        """The layer's line features (the parts of multi-lines) as 2-D WKB; features with a coordinate
        that is not a finite number are dropped and counted (``roads_nonfinite_dropped``), as are those
        the transformation to the working CRS cannot map (``roads_unreadable_skipped``)."""
        fields = _field_index(layer, "highway", "other_tags", "tunnel", "structure")
        transform = self.transform_for(srs)
        self.set_filter(layer, srs)
        if "highway" in fields:
            classes = ", ".join("'" + c.replace("'", "''") + "'" for c in self.options.road_classes)
            layer.SetAttributeFilter(f"highway IN ({classes})")
        else:
            layer.SetAttributeFilter(None)
        layer.ResetReading()
        tags_i, tunnel_i = fields.get("other_tags"), fields.get("tunnel")
        structure_i = fields.get("structure")         # Mapbox Streets vector tiles: structure = tunnel / bridge
        check_tunnels = self.options.drop_tunnels and (tags_i is not None or tunnel_i is not None
                                                       or structure_i is not None)
        out, start = self.data.road_wkb, len(self.data.road_wkb)
        owners: List[int] = []                        # the feature (its number in the reading) of each line
        number = -1
        for feature in layer:
            number += 1
            if check_tunnels and (is_tunnel(feature.GetField(tunnel_i) if tunnel_i is not None else None,
                                            feature.GetField(tags_i) if tags_i is not None else None)
                                  or (structure_i is not None and feature.GetField(structure_i) == "tunnel")):
                self.data.count("roads_tunnel_skipped")
                continue
            geometry = feature.GetGeometryRef()
            if geometry is None or geometry.IsEmpty():
                self.data.count("roads_empty_skipped")
                continue
            if transform is not None:
                geometry = geometry.Clone()
                try:
                    mapped = geometry.Transform(transform) == 0
                except RuntimeError:
                    mapped = False
                if not mapped:
                    finite = wkb_is_finite(bytes(feature.GetGeometryRef().ExportToWkb(ogr.wkbNDR)))
                    self.data.count("roads_unreadable_skipped" if finite else "roads_nonfinite_dropped")
                    continue
            flat = ogr.GT_Flatten(geometry.GetGeometryType())
            parts = [geometry] if flat == ogr.wkbLineString else \
                [geometry.GetGeometryRef(i) for i in range(geometry.GetGeometryCount())] \
                if flat == ogr.wkbMultiLineString else []     # a polygon or point of a mixed layer: not a road
            for part in parts:
                if part.GetPointCount() >= 2:
                    if part.GetCoordinateDimension() != 2:
                        part = part.Clone()
                        part.FlattenTo2D()
                    out.append(bytes(part.ExportToWkb(ogr.wkbNDR)))
                    owners.append(number)
        self._drop_nonfinite_roads(layer, start, owners, transform is not None)
        self.note_ranges(layer, {"road_wkb": start})

    def _drop_nonfinite_roads(self, layer: ogr.Layer, start: int, owners: List[int], transformed: bool) -> None:
        """Drop (and count) the features whose lines, ``road_wkb[start:]``, have a coordinate that is not a
        finite number, checked in one pass; extend ``road_extent`` by the others."""
        lines = self.data.road_wkb[start:]
        if not lines:
            return
        xy = np.frombuffer(b"".join(line[9:] for line in lines), "<f8").reshape(-1, 2)
        if not np.isfinite(xy).all():
            bad = sorted({owners[i] for i, line in enumerate(lines)
                          if not np.isfinite(np.frombuffer(line, "<f8", offset=9)).all()})
            source_finite = dict.fromkeys(bad, False)
            if transformed:                           # non-finite in the source, or made so by the transformation?
                wanted = set(bad)
                layer.ResetReading()
                for number, feature in enumerate(layer):
                    if number in wanted:
                        geometry = feature.GetGeometryRef()
                        source_finite[number] = wkb_is_finite(bytes(geometry.ExportToWkb(ogr.wkbNDR)))
            for number in bad:
                self.data.count("roads_unreadable_skipped" if source_finite[number] else "roads_nonfinite_dropped")
            dropped = set(bad)
            lines = [line for line, owner in zip(lines, owners) if owner not in dropped]
            self.data.road_wkb[start:] = lines
            if not lines:
                return
            xy = np.frombuffer(b"".join(line[9:] for line in lines), "<f8").reshape(-1, 2)
        low, high = xy.min(0), xy.max(0)
        if self.data.road_extent is not None:
            low = np.minimum(low, self.data.road_extent[:2])
            high = np.maximum(high, self.data.road_extent[2:])
        self.data.road_extent = (float(low[0]), float(low[1]), float(high[0]), float(high[1]))

    def building_attributes(self, row: Dict[object, object], declared: Sequence[Tuple[str, str]],
                            osm: bool) -> Tuple[str, Sequence[str]]:
        """A building feature's attributes as JSON text: of an OSM file the fields that are set, in the
        driver's order, then the tags of ``other_tags`` unpacked, each as text; of any other layer every
        field (NULL as null), as GDAL gives it. Also the names it holds."""
        if not osm:
            return attributes_json({name: row[("attribute", name)] for name, _ in declared}), ()
        attributes = {name: row[key] for name, key in self.osm_keys(declared) if row[key] is not None}
        attributes.update(parse_other_tags(row.get(("attribute", "other_tags"))))
        text = json.dumps(attributes, ensure_ascii=False, separators=(",", ":"))   # every value text
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            text = json.dumps(attributes, separators=(",", ":"))
        return text, attributes.keys()

    def osm_keys(self, declared: Sequence[Tuple[str, str]]) -> List[Tuple[str, Tuple[str, str]]]:
        """(name, row key) of an OSM layer's fields other than ``other_tags`` (made once a layer)."""
        if getattr(self, "_osm_keys", (None,))[0] is not declared:
            self._osm_keys = (declared, [(name, ("attribute", name)) for name, _ in declared if name != "other_tags"])
        return self._osm_keys[1]

    def note_ranges(self, layer: ogr.Layer, before: Dict[str, int]) -> None:
        """Record which features of each kind ``layer`` gave (``SourceData.layer_ranges``)."""
        for kind, first in before.items():
            end = len(getattr(self.data, kind))
            if end > first:
                self.data.layer_ranges.append((kind, self.current_file, layer.GetName(), first, end))

    def read_polygons(self, layer: ogr.Layer, srs: osr.SpatialReference, osm: bool, as_blocks: bool) -> None:
        fields = _field_index(layer, *POLYGON_FIELDS)
        definition = layer.GetLayerDefn()
        names: Dict[object, str] = {key: definition.GetFieldDefn(i).GetName() for key, i in fields.items()}
        # every field, under the key ("attribute", name): the buildings' attributes (``attributes_json``)
        declared = [(definition.GetFieldDefn(i).GetName(),
                     "str" if osm else ATTRIBUTE_KINDS.get(definition.GetFieldDefn(i).GetType(), "str"))
                    for i in range(definition.GetFieldCount())]
        if not as_blocks:
            names.update({("attribute", name): name for name, _ in declared})
        transform = self.transform_for(srs)
        self.set_filter(layer, srs)
        if osm:
            layer.SetAttributeFilter('building IS NOT NULL OR landuse IS NOT NULL OR leisure IS NOT NULL '
                                     'OR "natural" IS NOT NULL OR amenity IS NOT NULL')
        else:
            layer.SetAttributeFilter(None)
        layer.ResetReading()
        first = len(self.data.buildings)
        before = {kind: len(getattr(self.data, kind)) for kind in POLYGON_KINDS}
        unmapped = self.data.report.get("buildings_unreadable_skipped", 0)
        has_building_field = "building" in fields
        for row, data, fid in feature_rows(layer, names, arrow=osm):
            values = {key: row[key] for key in fields}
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
            attributes, names = self.building_attributes(row, declared, osm)
            if add_building(self.data, geometry, tags, building_source_id(tags, fid), attributes) and osm:
                known = self.data.attribute_fields
                for name in names:                        # the names of the buildings kept, as they come
                    if name not in known:
                        known[name] = "str"
        self.note_ranges(layer, before)
        if not osm and len(self.data.buildings) > first:
            note_attribute_fields(self.data, declared)
        elif osm:                                    # the driver's fields first, then the other tags as met
            known = self.data.attribute_fields
            ordered = [name for name, _ in declared if name in known]
            ordered += [name for name in known if name not in ordered]
            self.data.attribute_fields = {name: known[name] for name in ordered}
        unmapped = self.data.report.get("buildings_unreadable_skipped", 0) - unmapped
        if not as_blocks and len(self.data.buildings) > first:
            self.data.building_layers.append((self.current_file, layer.GetName(), crsmod.describe(srs), first,
                                              len(self.data.buildings)))
        elif not as_blocks and unmapped and transform is not None:
            raise InputError(f"{self.current_file}: none of the {unmapped} buildings of layer {layer.GetName()!r} "
                             f"can be transformed from its CRS ({crsmod.describe(srs)}) to the working CRS "
                             f"({self.data.working_crs}): is the layer's CRS the one its coordinates are in?")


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


#: the lists of ``SourceData`` whose features the stray rule looks at (``road_wkb``: one line each)
FEATURE_KINDS = ("road_wkb", "buildings", "green", "water", "blocks")
POLYGON_KINDS = FEATURE_KINDS[1:]
#: the report's word for each kind's strays (``{word}_stray_dropped``)
STRAY_WORDS = {"road_wkb": "roads", "buildings": "buildings", "green": "landuse", "water": "landuse",
               "blocks": "blocks"}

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
              osm_options: Sequence[str] = (), centre_lonlat: Optional[Tuple[float, float]] = None) -> SourceData:
    """Read every source; then leave out the stray features (``find_strays``), after reading everything
    again in the working CRS of the main data's centre where the strays had moved the CRS elsewhere."""
    if not sources and blocks is None:
        raise InputError("no input: give at least one road or building source")
    reader = _Reader(options, centre_lonlat)
    opened = []  # keep datasets alive while their layers are read
    plan: List[Tuple[str, ogr.Layer, osr.SpatialReference, str, bool]] = []
    for uri, as_blocks in [(s, False) for s in sources] + ([(blocks, True)] if blocks else []):
        dataset, layers = open_vector(uri, scratch, osm_options)
        opened.append(dataset)
        osm = is_osm(dataset)
        reader.data.files.append(split_uri(uri)[0])
        for layer in layers:
            if osm:
                roles = [{"lines": "roads", "multipolygons": "polygons"}.get(layer.GetName())]
            else:
                roles = _gdal_call(split_uri(uri)[0], layer_roles, layer)
            for role in roles:
                if role is None or (as_blocks and role != "polygons"):
                    continue
                plan.append((uri, layer, layer_srs(layer, uri, options), role, as_blocks))
    if not plan:
        raise InputError(f"{', '.join(list(sources) + ([blocks] if blocks else []))}: no line or polygon layer found")
    if options.road_classes == ():
        raise InputError("no road classes chosen: give at least one highway class")
    _gdal_call(split_uri(plan[0][0])[0], reader.choose_crs, [(layer, srs) for _, layer, srs, _, _ in plan])
    for uri, layer, srs, role, as_blocks in plan:
        reader.current_file = split_uri(uri)[0]
        if role == "roads":
            _gdal_call(reader.current_file, reader.read_roads, layer, srs)
        else:
            _gdal_call(reader.current_file, reader.read_polygons, layer, srs,
                       osm=layer.GetName() == "multipolygons" and reader_is_osm(layer), as_blocks=as_blocks)
    del opened
    if options.stray_km > 0:
        strays = find_strays(reader.data, options.stray_km)
        if strays.count and centre_lonlat is None and options.bbox_lonlat is None and \
                strays.centre_lonlat is not None and _moves_crs(reader, strays.centre_lonlat):
            return _read_all(sources, blocks, options, scratch, osm_options, strays.centre_lonlat)
        drop_strays(reader.data, strays)
    return reader.data


def _moves_crs(reader: _Reader, centre_lonlat: Tuple[float, float]) -> bool:
    """Whether the main data's centre gives another working CRS than the one the reading chose (False where
    it gives none: data near a pole)."""
    try:
        return not reader.working_crs_at(*centre_lonlat).IsSame(reader.working)
    except InputError:
        return False


def _gdal_call(path: str, function, *args, **kwargs):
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
    return bool(_field_index(layer, "osm_way_id", "other_tags"))

