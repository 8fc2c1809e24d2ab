"""What a feature's tags and fields mean: road classes, a building's height and levels, land use that marks
a block as known to be empty, and the input attributes a building keeps as JSON text."""

from __future__ import annotations

import json
import math
import re
import struct
from typing import Dict, Optional, Tuple

from osgeo import ogr


#: OSM highway classes whose centrelines bound city blocks (data-stats.md, sec. "Method").
DEFAULT_ROAD_CLASSES: Tuple[str, ...] = (
    "motorway", "motorway_link", "trunk", "trunk_link", "primary", "primary_link", "secondary",
    "secondary_link", "tertiary", "tertiary_link", "unclassified", "residential", "living_street", "road",
)
#: Storey height used where only ``building:levels`` is tagged, in metres.
STOREY_HEIGHT_M = 3.0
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

#: attribute names (lower case) that the polygon reader looks at
POLYGON_FIELDS = ("building", "other_tags", "osm_id", "osm_way_id", "height", "building:height", "building:levels",
                  "building_levels", "levels", "leisure", "landuse", "natural", "amenity")

#: one ``"key"=>"value"`` pair of the OSM driver's ``other_tags`` (a backslash escapes the next character);
#: the loops unrolled, twice as fast as ``(?:[^"\\]|\\.)*`` with the same matches (on Queens' and Helsinki's
#: 54,898 ``other_tags``)
_TAG_PATTERN = re.compile(r'"([^"\\]*(?:\\.[^"\\]*)*)"=>"([^"\\]*(?:\\.[^"\\]*)*)"')
_NUMBER = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|meters|metres|ft|feet|')?\s*$", re.IGNORECASE)
_FEET_INCHES = re.compile(r"^\s*([0-9]+)\s*'\s*([0-9]+(?:\.[0-9]+)?)\s*\"\s*$")


UINT = {1: struct.Struct("<I"), 0: struct.Struct(">I")}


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
