"""Between QGIS feature sources / sinks and the engine's plain data, with CRS handling in one place."""

from __future__ import annotations

import os
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

from qgis.core import (QgsCoordinateReferenceSystem, QgsFeature, QgsFeatureRequest, QgsFeatureSink,
                       QgsFeatureSource, QgsField, QgsFields, QgsGeometry, QgsProcessingException, QgsRectangle)
from qgis.PyQt.QtCore import QVariant

from .engine.common.errors import InputError
from .engine.reading import crs as engine_crs
from .engine.reading.osm_tags import (POLYGON_FIELDS, attributes_json, building_source_id, building_tags,
                                      is_tunnel, parse_other_tags, polygon_role)
from .engine.reading.source_data import SourceData
from .engine.reading.sources import add_building, add_landuse, add_road, note_attribute_fields
from .engine.reading.ogr_layers import polygons_of, quiet_geometry_messages
from .reprojection import Reprojection, describe, osr_srs

QVARIANT = {"int": QVariant.Int, "int64": QVariant.LongLong, "real": QVariant.Double, "str": QVariant.String}


def qgs_fields(schema: Sequence[Tuple[str, str]], string_width: int = 0) -> QgsFields:
    """QGIS fields of an engine schema ((name, "int" | "int64" | "real" | "str")); ``string_width`` > 0: the
    width of the text fields (a Shapefile's column width; 0: the format's default)."""
    fields = QgsFields()
    for name, kind in schema:
        fields.append(QgsField(name, QVARIANT[kind], "", string_width if kind == "str" else 0))
    return fields


def writes_shapefile(algorithm, parameters, key: str, context) -> bool:
    """Whether the feature sink ``key`` is written to a Shapefile (a ``.shp`` destination)."""
    dest = algorithm.parameterAsOutputLayer(parameters, key, context) or ""
    return dest.split("|", 1)[0].lower().endswith(".shp")


def shapefile_renames(algorithm, parameters, key: str, context, names: Sequence[str],
                      before: Sequence[str] = ()) -> Dict[str, str]:
    """{name: its Shapefile name} of the fields ``names`` a Shapefile destination ``key`` could not keep
    (``engine.generation.schema.shapefile_names``; ``before``: the layer's fields ahead of them, kept as they are);
    empty for any other destination."""
    if not writes_shapefile(algorithm, parameters, key, context):
        return {}
    from .engine.generation.schema import shapefile_names
    return {old: new for old, new in zip(names, shapefile_names(names, before)) if old != new}


def renames_line(renamed: Dict[str, str]) -> str:
    """The log line that names the fields a Shapefile renamed."""
    return ("Shapefile field names are at most 10 characters: " + ", ".join(f"{a} -> {b}" for a, b in renamed.items())
            + " (the style beside the file shows the input names as aliases)")


def require_crs(source: QgsFeatureSource, label: str) -> QgsCoordinateReferenceSystem:
    crs = source.sourceCrs()
    if not crs.isValid():
        raise QgsProcessingException(f"{label} has no CRS: set the layer's CRS (Layer Properties > Source) first")
    return crs


def working_crs(source: QgsFeatureSource, label: str,
                centre_lonlat: Optional[Tuple[float, float]] = None) -> QgsCoordinateReferenceSystem:
    """The local metric CRS the engine works in: the source's own if metric, else its UTM zone at the centre
    of its extent, or at ``centre_lonlat`` (WGS 84 longitude, latitude: the main data's centre that the
    stray rule found, ``engine.reading.strays.find_strays``) where given."""
    crs = require_crs(source, label)
    if source.featureCount() == 0:
        raise QgsProcessingException(f"{label} is empty: it has no features")
    if centre_lonlat is not None:
        centre = transform(QgsCoordinateReferenceSystem("EPSG:4326"), crs).point(*centre_lonlat)
    else:
        extent: QgsRectangle = source.sourceExtent()
        centre = (extent.center().x(), extent.center().y())
    try:
        working = engine_crs.choose_working_crs(osr_srs(crs), centre)
    except (ValueError, InputError) as err:
        raise QgsProcessingException(f"{label}: {err}") from err
    label_text = engine_crs.describe(working)
    if label_text.startswith("EPSG:"):
        return QgsCoordinateReferenceSystem(label_text)
    return QgsCoordinateReferenceSystem.fromWkt(working.ExportToWkt())


def _shapely(geometry: QgsGeometry):
    """A geometry (2-D, as ``Reprojection.geometry`` gives it) as shapely, or None where GEOS cannot read it
    (e.g. a 2-point ring)."""
    from shapely import wkb
    from shapely.errors import ShapelyError
    try:
        return wkb.loads(bytes(geometry.asWkb()))
    except (ValueError, TypeError, ShapelyError):
        return None


def read_features(data: SourceData, source: QgsFeatureSource, role: str, to_working: Reprojection,
                  feedback, road_field: Optional[str] = None, road_classes: Iterable[str] = (),
                  progress=None, feature_parts: Optional[Dict[int, range]] = None) -> None:
    """Append a source's features to ``data`` as roads, buildings (+ land use) or blocks, in the working CRS.
    ``progress``: an engine callback of the reading's [0, 1]; cancelled, the reading stops (the caller
    looks at ``feedback.isCanceled()``). ``feature_parts`` (buildings), if given, receives for each feature
    read as a building its feature id -> the range of its parts in ``data.buildings`` (empty where its
    geometry held no usable polygon)."""
    from .engine.common.progress import Cancelled
    with quiet_geometry_messages():
        try:
            _read(data, source, role, to_working, feedback, road_field, set(road_classes), progress, feature_parts)
        except Cancelled:
            return


#: an input attribute's kind in the city graph by its QVariant type (others, dates among them: text)
ATTRIBUTE_KINDS = {QVariant.Int: "int", QVariant.Bool: "int", QVariant.UInt: "int64", QVariant.LongLong: "int64",
                   QVariant.ULongLong: "int64", QVariant.Double: "real"}


def attribute_kind(field: QgsField) -> str:
    """The city graph's kind ("int", "int64", "real", "str") of a QGIS field."""
    return ATTRIBUTE_KINDS.get(field.type(), "str")


def plain_value(value):
    """A QGIS attribute value as plain Python: None for NULL, ints, floats, text; dates and times as ISO
    text; lists item by item; anything else as its text."""
    from qgis.PyQt.QtCore import QByteArray, QDate, QDateTime, Qt, QTime
    if value is None or (isinstance(value, QVariant) and value.isNull()):
        return None
    if isinstance(value, QVariant):
        value = value.value()
        if value is None:
            return None
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float, str)):
        return value
    if isinstance(value, (QDate, QDateTime, QTime)):
        return value.toString(Qt.ISODate) if value.isValid() else None
    if isinstance(value, QByteArray):
        return bytes(value).hex()
    if isinstance(value, (list, tuple)):
        return [plain_value(v) for v in value]
    return str(value)


def is_osm_polygons(fields: QgsFields) -> bool:
    """Whether a layer's fields are those of GDAL's OSM multipolygons layer (``osm_way_id``, ``other_tags``),
    whose buildings' attributes are read as the command line reads them (``engine.reading.sources``)."""
    names = {name.lower() for name in fields.names()}
    return {"osm_way_id", "other_tags"} <= names


def _read(data: SourceData, source: QgsFeatureSource, role: str, to_working: Reprojection,
          feedback, road_field: Optional[str], classes: set, progress,
          feature_parts: Optional[Dict[int, range]] = None) -> None:
    names = {f.name().lower(): f.name() for f in source.fields()}
    # the buildings' input attributes (as engine.reading.sources reads them): of an OSM layer the fields that are
    # set, then the tags of other_tags unpacked, each as text; of any other layer every field (NULL: None)
    declared = [(f.name(), attribute_kind(f)) for f in source.fields()]
    osm = role == "buildings" and is_osm_polygons(source.fields())
    other_tags = names.get("other_tags")
    first_building = len(data.buildings)
    try:
        _read_features(data, source, role, to_working, feedback, road_field, classes, progress, feature_parts,
                       names, declared, osm, other_tags)
    finally:
        if role == "buildings" and len(data.buildings) > first_building:
            if osm:                                # the layer's fields first, then the other tags as met
                known = data.attribute_fields
                ordered = [name for name, _ in declared if name in known]
                ordered += [name for name in known if name not in ordered]
                data.attribute_fields = {name: known[name] for name in ordered}
            else:
                note_attribute_fields(data, declared)


def _attributes(feature: QgsFeature, declared, osm: bool, other_tags: Optional[str]):
    """(the feature's attributes as ``attributes_json`` text, the names it holds)."""
    values = [plain_value(v) for v in feature.attributes()]
    if not osm:
        return attributes_json({name: v for (name, _), v in zip(declared, values)}), ()
    attributes = {name: str(v) for (name, _), v in zip(declared, values) if v is not None and name != other_tags}
    if other_tags is not None:
        attributes.update(parse_other_tags(plain_value(feature[other_tags])))
    return attributes_json(attributes), attributes.keys()


def _read_features(data: SourceData, source: QgsFeatureSource, role: str, to_working: Reprojection,
                   feedback, road_field: Optional[str], classes: set, progress, feature_parts, names, declared,
                   osm: bool, other_tags: Optional[str]) -> None:
    total = max(source.featureCount(), 1)
    for n, feature in enumerate(source.getFeatures(QgsFeatureRequest())):
        if feedback is not None and feedback.isCanceled():
            return
        if progress is not None and n % 200 == 0:
            progress(n / total, f"reading {role}")
        geometry = feature.geometry()
        if geometry is None or geometry.isEmpty():
            data.count(f"{role}_empty_skipped")
            continue
        geometry = to_working.geometry(geometry)
        if geometry is None:
            data.count(f"{role}_unreadable_skipped")
            continue
        shape = _shapely(geometry)
        if shape is None:
            data.count(f"{role}_unreadable_skipped")
            continue
        if role == "roads":
            if road_field and road_field in source.fields().names() and str(feature[road_field]) not in classes:
                data.count("roads_other_class_skipped")
                continue
            if is_tunnel(_text(feature, names.get("tunnel")), _text(feature, names.get("other_tags"))):
                data.count("roads_tunnel_skipped")
                continue
            add_road(data, shape)
        elif role == "blocks":
            data.blocks.extend(polygons_of(shape, data, "blocks"))
        else:
            values: Dict[str, Optional[str]] = {}
            for key in POLYGON_FIELDS:
                if key in names:
                    values[key] = _text(feature, names[key])
            kind = polygon_role(values, "building" in names)
            if kind == "building":
                first = len(data.buildings)
                attributes, held = _attributes(feature, declared, osm, other_tags)
                tags = building_tags(values)
                if add_building(data, shape, tags, building_source_id(tags, feature.id()), attributes) and osm:
                    known = data.attribute_fields
                    for name in held:                     # the names of the buildings kept, as they come
                        if name not in known:
                            known[name] = "str"
                if feature_parts is not None:
                    feature_parts[feature.id()] = range(first, len(data.buildings))
            elif kind is not None:
                add_landuse(data, shape, kind)


def polygons_with_values(source: QgsFeatureSource, field: str, to_working: Reprojection):
    """(shapely polygons in the working CRS, float values of ``field``; NaN where NULL) of a polygon source."""
    polygons, values = [], []
    with quiet_geometry_messages():
        for feature in source.getFeatures():
            geometry = feature.geometry()
            geometry = None if geometry.isEmpty() else to_working.geometry(geometry)
            if geometry is None:
                continue
            shape = _shapely(geometry)
            if shape is None:
                continue
            polygons.append(shape if shape.is_valid else shape.buffer(0))
            value = _text(feature, field)
            try:
                values.append(float(value) if value is not None else float("nan"))
            except ValueError:
                values.append(float("nan"))
    return polygons, values


def _text(feature: QgsFeature, field: Optional[str]) -> Optional[str]:
    """A field's value as text, None where the field is absent or NULL."""
    if field is None:
        return None
    value = feature[field]
    return None if value is None or value == QVariant() else str(value)


def write_records(sink: QgsFeatureSink, fields: QgsFields, records, to_output: Reprojection,
                  feedback=None, progress=None, total: int = 0) -> int:
    """Write (shapely geometry or WKB, row) records to a sink in the output CRS; returns the count.
    Cancelled (``feedback``), it raises ``engine.common.progress.Cancelled``; a feature the sink refuses raises
    QgsProcessingException: the sink holds part of the records (``Outputs.discard`` removes it). ``progress``: an engine callback, told the share of ``total`` written."""
    from .engine.common.progress import Cancelled
    count = 0
    for geometry, row in records:
        if feedback is not None and feedback.isCanceled():
            raise Cancelled()
        if progress is not None and count % 500 == 0:
            progress(count / max(total, 1), "writing")
        qgeometry = to_output.wkb(geometry if isinstance(geometry, bytes) else geometry.wkb)
        if qgeometry is None:
            raise QgsProcessingException(f"Feature {count + 1} could not be transformed to the output CRS "
                                         f"({describe(to_output.target)})")
        feature = QgsFeature(fields)
        feature.setGeometry(qgeometry)
        feature.setAttributes([None if (isinstance(v, float) and v != v) else v for v in row])
        if not sink.addFeature(feature, QgsFeatureSink.FastInsert):
            # a refused feature (a value too long for its field, a geometry of another type) would leave the
            # output short of it: the run fails instead (``Outputs.write`` removes what was written)
            error = sink.lastError() if hasattr(sink, "lastError") else ""
            raise QgsProcessingException(f"Feature {count + 1} could not be written to the output"
                                         + (f": {error}" if error else ""))
        count += 1
    return count


class Outputs:
    """The sinks one run writes, so that a run that is cancelled or fails leaves none of them behind.

    Used as ``with Outputs(algorithm, parameters, context) as outputs: dest = outputs.write(...)``. On
    leaving with an exception it removes what the run wrote: the file of a plain file destination (with
    its sidecars: a shapefile's .dbf, a GeoPackage's -wal), or the layer of an ``ogr:dbname=...
    table=...`` destination (a memory layer goes with the run's context); ``engine.common.progress.Cancelled``
    leaves as ``city_inputs.cancelled()``, the QgsProcessingException of a cancelled run.
    """

    def __init__(self, algorithm, parameters, context) -> None:
        self.algorithm, self.parameters, self.context = algorithm, parameters, context
        self.destinations: List[str] = []

    def __enter__(self) -> "Outputs":
        return self

    def __exit__(self, kind, error, trace) -> bool:
        if error is None:
            return False
        self.discard()
        from .engine.common.progress import Cancelled
        if isinstance(error, Cancelled):
            from .processing.city_inputs import cancelled
            raise cancelled() from None
        return False

    def write(self, key: str, fields: QgsFields, kind, crs: QgsCoordinateReferenceSystem, records,
              to_output: Reprojection, feedback, progress=None, total: int = 0) -> Optional[str]:
        """``parameterAsSink`` and ``write_records``; the sink is closed when this returns (or raises).
        None where the (optional) destination is not wanted."""
        import traceback
        sink, dest = self.algorithm.parameterAsSink(self.parameters, key, self.context, fields, kind, crs)
        if sink is None:
            return None
        self.destinations.append(dest)
        try:
            write_records(sink, fields, records, to_output, feedback, progress, total)
        except BaseException as err:
            traceback.clear_frames(err.__traceback__)     # no frame keeps the writer open
            del sink
            raise
        del sink
        return dest

    def discard(self) -> None:
        from .processing.base import FILE_DATABASES
        for dest in self.destinations:
            if dest.startswith(FILE_DATABASES):
                _drop_table(dest)
            else:
                path = dest.split("|", 1)[0]
                if os.path.isfile(path):
                    _remove_dataset(path)
        self.destinations.clear()


def _remove_dataset(path: str) -> None:
    """Remove a file dataset and its sidecars (GDAL knows which files make it)."""
    from osgeo import gdal
    driver = gdal.IdentifyDriver(path)
    if driver is not None and driver.Delete(path) == 0 and not os.path.exists(path):
        return
    for name in (path, path + "-wal", path + "-shm", path + "-journal"):
        if os.path.exists(name):
            os.remove(name)


def _drop_table(dest: str) -> None:
    """Remove the layer an ``ogr:dbname='file' table="name"`` destination added to its file."""
    from osgeo import ogr
    from qgis.core import QgsDataSourceUri
    uri = QgsDataSourceUri(dest.split(":", 1)[1])
    data = ogr.Open(uri.database(), 1) if uri.database() and os.path.exists(uri.database()) else None
    if data is None:
        return
    for k in range(data.GetLayerCount()):
        if data.GetLayer(k).GetName() == uri.table():
            data.DeleteLayer(k)
            break
    data = None


def transform(source: QgsCoordinateReferenceSystem, target: QgsCoordinateReferenceSystem) -> Reprojection:
    """The transformation from ``source`` to ``target`` (``reprojection``: by OSR, safe in a task's thread);
    a ``QgsProcessingException`` where there is none."""
    try:
        return Reprojection(source, target)
    except InputError as err:
        raise QgsProcessingException(str(err)) from err
