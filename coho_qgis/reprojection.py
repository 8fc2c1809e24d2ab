"""The plugin's coordinate transformations (layers to the working CRS and results back), by GDAL's OSR
rather than ``QgsCoordinateTransform``.

Why: QGIS 3.22's transformations depend on a per-thread PROJ state that a task's thread does not own. In
the test process (pytest-qgis), after a *Fill missing heights* dock run and the end of its pool thread
(30 s idle), a ``QgsCoordinateTransform`` came out invalid and left geometries as they were while reporting
success: *Build city graph* read Helsinki's roads still in degrees as UTM metres (16,179 faces, none a city
block), and results went back through the same kind of transformation, whose failure was not checked.
(In a real QGIS window the same runs with a 35 s pause gave correct results with the old code too.) GDAL
keeps a PROJ context per thread, a failed transformation is caught here, and the command line reprojects
with the same OSR transformations, so both read a layer alike. The price: PROJ's default operation between
two CRSs is used, not a datum transformation chosen in the QGIS project's settings.
"""

from __future__ import annotations

from typing import Optional, Tuple

from osgeo import ogr, osr
from qgis.core import QgsCoordinateReferenceSystem, QgsGeometry

from .engine.common.errors import InputError
from .engine.reading import crs as engine_crs
from .engine.reading.ogr_layers import wkb_is_finite


def describe(crs: QgsCoordinateReferenceSystem) -> str:
    """A CRS's name for a message: its authority id, else its description."""
    return crs.authid() or crs.description() or "a CRS without a name"


def osr_srs(crs: QgsCoordinateReferenceSystem) -> osr.SpatialReference:
    """The OSR twin of a QGIS CRS (its EPSG code where it has one, else its WKT), x = easting or longitude;
    an ``InputError`` where GDAL cannot read it."""
    authid = crs.authid()
    if authid.upper().startswith("EPSG:"):
        return engine_crs.srs_from_user(authid)
    return engine_crs.srs_from_user(crs.toWkt(QgsCoordinateReferenceSystem.WKT_PREFERRED_GDAL))


def flat(geometry: QgsGeometry) -> QgsGeometry:
    """A 2-D copy of a geometry (Z and M dropped)."""
    copy = QgsGeometry(geometry.constGet().clone())
    copy.get().dropZValue()
    copy.get().dropMValue()
    return copy


class Reprojection:
    """From one QGIS CRS to another, for 2-D points and geometries; the identity between equal CRSs."""

    def __init__(self, source: QgsCoordinateReferenceSystem, target: QgsCoordinateReferenceSystem) -> None:
        """An ``InputError`` where GDAL cannot read either CRS or finds no operation between them."""
        self.source, self.target = source, target
        self._transform = None
        if source != target:
            try:
                self._transform = osr.CoordinateTransformation(osr_srs(source), osr_srs(target))
            except RuntimeError as err:
                raise InputError(f"no transformation from {describe(source)} to {describe(target)}: {err}") from err

    def point(self, x: float, y: float) -> Tuple[float, float]:
        if self._transform is None:
            return x, y
        out = self._transform.TransformPoint(x, y)
        return out[0], out[1]

    def geometry(self, geometry: QgsGeometry) -> Optional[QgsGeometry]:
        """A 2-D copy of ``geometry`` in the target CRS; None where it is null or cannot be transformed (a
        coordinate outside the target's domain, or one that comes out not finite)."""
        if geometry.isNull():
            return None
        plane = flat(geometry)
        return plane if self._transform is None else self._transformed(bytes(plane.asWkb()))

    def wkb(self, data: bytes) -> Optional[QgsGeometry]:
        """``geometry`` of a WKB geometry (the engine's results, written back: straight through OGR)."""
        if self._transform is None:
            geometry = QgsGeometry()
            geometry.fromWkb(data)
            return self.geometry(geometry)
        return self._transformed(data)

    def _transformed(self, data: bytes) -> Optional[QgsGeometry]:
        """The WKB geometry ``data`` in 2-D in the target CRS, or None (``geometry``)."""
        try:
            shape = ogr.CreateGeometryFromWkb(data)
            if shape is None:
                return None
            shape.FlattenTo2D()
            if shape.Transform(self._transform) != 0:
                return None
        except RuntimeError:
            return None
        out_data = bytes(shape.ExportToWkb(ogr.wkbNDR))
        if not wkb_is_finite(out_data):
            return None
        out = QgsGeometry()
        out.fromWkb(out_data)
        return out
