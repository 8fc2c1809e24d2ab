"""Stage 1: read roads, buildings, land use (or given blocks) from OGR sources into the working CRS.

Any OGR vector source works: OSM ``.pbf/.osm(.gz/.bz2)`` through GDAL's OSM driver, GeoJSON, FlatGeobuf,
GeoPackage, Shapefile (gzip files are read in place, bzip2 ones unpacked to a temporary file first). A source may name one layer as ``PATH|layername=NAME`` (the QGIS convention).
Layers take their role from their geometry: lines are roads, polygons are buildings (or blocks, where the
user passes them as blocks). OSM files give roads (``lines`` with a ``highway`` tag), buildings and the
land use that marks blocks as known to be empty (parks, water).

Every building keeps its tagged levels (``tagged_levels``) and its input feature's attributes as JSON text
(``attributes_json``; OSM: the fields that are set, then ``other_tags`` unpacked). Features far from the
main data are left out (``find_strays``, ``drop_strays``), and the working CRS is chosen where the main
data is (docs/city-graph.md, "Stray features")."""

from __future__ import annotations

import json
import math
import tempfile
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import gdal, ogr, osr
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from ..common.errors import InputError
from . import crs as crsmod
from .ogr_columns import feature_rows
from .ogr_layers import (OSM_GENERAL_INDEX, OSM_UNSORTED, explode, field_index, finite_extent, gdal_call,
                         in_degrees, is_osm, layer_roles, layer_srs, open_vector, polygons_of,
                         quiet_geometry_messages, reader_is_osm, split_uri, to_shapely, wkb_is_finite)
from .osm_tags import (ATTRIBUTE_KINDS, POLYGON_FIELDS, attributes_json, building_height, building_source_id,
                       building_tags, is_tunnel, parse_other_tags, polygon_role, tagged_levels)
from .source_data import ReadOptions, SourceData
from .strays import POLYGON_KINDS, drop_strays, find_strays

gdal.UseExceptions()
ogr.UseExceptions()


def note_attribute_fields(data: "SourceData", fields: Sequence[Tuple[str, str]]) -> None:
    """Add (name, kind) to the attribute fields the buildings carry; a name read with two kinds is text
    (with "int" and "int64": "int64")."""
    for name, kind in fields:
        known = data.attribute_fields.get(name)
        if known is None:
            data.attribute_fields[name] = kind
        elif known != kind:
            data.attribute_fields[name] = "int64" if {known, kind} == {"int", "int64"} else "str"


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
    for line in explode(geometry, LineString):
        if line.length > 0.0:
            data.road_wkb.append(LineString(np.asarray(line.coords)[:, :2]).wkb if line.has_z else line.wkb)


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
        fields = field_index(layer, "highway", "other_tags", "tunnel", "structure")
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
        fields = field_index(layer, *POLYGON_FIELDS)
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
                roles = gdal_call(split_uri(uri)[0], layer_roles, layer)
            for role in roles:
                if role is None or (as_blocks and role != "polygons"):
                    continue
                plan.append((uri, layer, layer_srs(layer, uri, options), role, as_blocks))
    if not plan:
        raise InputError(f"{', '.join(list(sources) + ([blocks] if blocks else []))}: no line or polygon layer found")
    if options.road_classes == ():
        raise InputError("no road classes chosen: give at least one highway class")
    gdal_call(split_uri(plan[0][0])[0], reader.choose_crs, [(layer, srs) for _, layer, srs, _, _ in plan])
    for uri, layer, srs, role, as_blocks in plan:
        reader.current_file = split_uri(uri)[0]
        if role == "roads":
            gdal_call(reader.current_file, reader.read_roads, layer, srs)
        else:
            gdal_call(reader.current_file, reader.read_polygons, layer, srs,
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
