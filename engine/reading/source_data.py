"""What reading gives (``SourceData``: roads, buildings, land use and blocks in the working CRS, with a
report of what was dropped) and the choices of reading (``ReadOptions``)."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from shapely import wkb
from shapely.geometry import MultiLineString, Polygon

from .osm_tags import DEFAULT_ROAD_CLASSES

#: Stray features (``find_strays``): the edge of the cells, in km, that link the data's vertices into
#: groups; a feature within this distance of the main data always belongs to it, one more than
#: 2 x sqrt(3) times it (34.6 km) from all of it never does (give or take ``STRAY_ROUND_M``). 0: no rule.
STRAY_CELL_KM = 10.0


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
    #: the buildings' outer rings (``geometry.outer_rings``) where ``find_strays`` made them, for the centroids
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
