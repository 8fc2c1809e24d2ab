"""Between QGIS feature sources / sinks and the engine's plain data, with CRS handling in one place."""

from __future__ import annotations

from typing import Dict, Iterable, Optional, Sequence, Tuple

from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsFeature, QgsFeatureRequest,
                       QgsFeatureSink, QgsFeatureSource, QgsField, QgsFields, QgsGeometry, QgsProcessingException,
                       QgsProject, QgsRectangle)
from qgis.PyQt.QtCore import QVariant

from .engine import crs as engine_crs
from .engine.sources import (POLYGON_FIELDS, SourceData, add_building, building_tags, add_landuse, add_road, is_tunnel, polygon_role,
                             polygons_of, quiet_geometry_messages)

QVARIANT = {"int": QVariant.Int, "real": QVariant.Double, "str": QVariant.String}


def qgs_fields(schema: Sequence[Tuple[str, str]]) -> QgsFields:
    fields = QgsFields()
    for name, kind in schema:
        fields.append(QgsField(name, QVARIANT[kind]))
    return fields


def require_crs(source: QgsFeatureSource, label: str) -> QgsCoordinateReferenceSystem:
    crs = source.sourceCrs()
    if not crs.isValid():
        raise QgsProcessingException(f"{label} has no CRS: set the layer's CRS (Layer Properties > Source) first")
    return crs


def working_crs(source: QgsFeatureSource, label: str) -> QgsCoordinateReferenceSystem:
    """The local metric CRS the engine works in: the source's own if metric, else its UTM zone."""
    crs = require_crs(source, label)
    if source.featureCount() == 0:
        raise QgsProcessingException(f"{label} is empty: it has no features")
    extent: QgsRectangle = source.sourceExtent()
    centre = extent.center()
    try:
        working = engine_crs.choose_working_crs(engine_crs.srs_from_user(crs.toWkt()), (centre.x(), centre.y()))
    except ValueError as err:
        raise QgsProcessingException(f"{label}: {err}") from err
    label_text = engine_crs.describe(working)
    if label_text.startswith("EPSG:"):
        return QgsCoordinateReferenceSystem(label_text)
    return QgsCoordinateReferenceSystem.fromWkt(working.ExportToWkt())


def _shapely(geometry: QgsGeometry):
    """The geometry in 2-D as shapely, or None where GEOS cannot read it (e.g. a 2-point ring)."""
    from shapely import wkb
    from shapely.errors import ShapelyError
    flat = QgsGeometry(geometry.constGet().clone())
    flat.get().dropZValue()
    flat.get().dropMValue()
    try:
        return wkb.loads(bytes(flat.asWkb()))
    except (ValueError, TypeError, ShapelyError):
        return None


def read_features(data: SourceData, source: QgsFeatureSource, role: str, to_working: QgsCoordinateTransform,
                  feedback, road_field: Optional[str] = None, road_classes: Iterable[str] = ()) -> None:
    """Append a source's features to ``data`` as roads, buildings (+ land use) or blocks, in the working CRS."""
    with quiet_geometry_messages():
        _read(data, source, role, to_working, feedback, road_field, set(road_classes))


def _read(data: SourceData, source: QgsFeatureSource, role: str, to_working: QgsCoordinateTransform,
          feedback, road_field: Optional[str], classes: set) -> None:
    names = {f.name().lower(): f.name() for f in source.fields()}
    total = max(source.featureCount(), 1)
    for n, feature in enumerate(source.getFeatures(QgsFeatureRequest())):
        if feedback is not None and feedback.isCanceled():
            return
        geometry = feature.geometry()
        if geometry is None or geometry.isEmpty():
            data.count(f"{role}_empty_skipped")
            continue
        geometry = QgsGeometry(geometry)
        if geometry.transform(to_working) != 0:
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
                add_building(data, shape, building_tags(values), str(feature.id()))
            elif kind is not None:
                add_landuse(data, shape, kind)
        if feedback is not None and n % 500 == 0:
            feedback.setProgress(30.0 * n / total)


def polygons_with_values(source: QgsFeatureSource, field: str, to_working: QgsCoordinateTransform):
    """(shapely polygons in the working CRS, float values of ``field``; NaN where NULL) of a polygon source."""
    polygons, values = [], []
    with quiet_geometry_messages():
        for feature in source.getFeatures():
            geometry = QgsGeometry(feature.geometry())
            if geometry.isEmpty() or geometry.transform(to_working) != 0:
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


def write_records(sink: QgsFeatureSink, fields: QgsFields, records, to_output: QgsCoordinateTransform,
                  feedback=None) -> int:
    """Write (shapely geometry or WKB, row) records to a sink in the output CRS; returns the count."""
    count = 0
    for geometry, row in records:
        if feedback is not None and feedback.isCanceled():
            break
        data = geometry if isinstance(geometry, bytes) else geometry.wkb
        qgeometry = QgsGeometry()
        qgeometry.fromWkb(data)
        qgeometry.transform(to_output)
        feature = QgsFeature(fields)
        feature.setGeometry(qgeometry)
        feature.setAttributes([None if (isinstance(v, float) and v != v) else v for v in row])
        sink.addFeature(feature, QgsFeatureSink.FastInsert)
        count += 1
    return count


def transform(source: QgsCoordinateReferenceSystem, target: QgsCoordinateReferenceSystem) -> QgsCoordinateTransform:
    return QgsCoordinateTransform(source, target, QgsProject.instance().transformContext())
