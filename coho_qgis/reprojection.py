"""The plugin's coordinate transformations (layers to the working CRS and results back), by GDAL's OSR
rather than ``QgsCoordinateTransform``.

Why: in QGIS 3.22 (PROJ 9.1, Debian 12) a ``QgsCoordinateTransform`` made in a Processing task's thread,
after an earlier task's pool thread had ended, came out invalid and left geometries as they were while
reporting success: in one QGIS session, after a *Fill missing heights* run and the pool's thread expiry
(30 s idle; ``tests/plugin/test_task_threads.py`` shortens it), *Build city graph* read Helsinki's roads
still in degrees as UTM metres (16,179 faces, none a city block); the results were written back through the
same kind of transformation. GDAL keeps a PROJ context per thread, and the command line reprojects with
the same OSR transformations, so both read a layer alike.
"""

from __future__ import annotations

from typing import Optional, Tuple

from osgeo import ogr, osr
from qgis.core import QgsCoordinateReferenceSystem, QgsGeometry

from .engine.reading import crs as engine_crs
from .engine.reading.ogr_layers import wkb_is_finite


def osr_srs(crs: QgsCoordinateReferenceSystem) -> osr.SpatialReference:
    """The OSR twin of a QGIS CRS (its EPSG code where it has one, else its WKT), x = easting or longitude."""
    authid = crs.authid()
    if authid.upper().startswith("EPSG:"):
        return engine_crs.srs_from_user(authid)
    return engine_crs.srs_from_user(crs.toWkt(QgsCoordinateReferenceSystem.WKT_PREFERRED_GDAL))


class Reprojection:
    """From one QGIS CRS to another, for 2-D points and geometries; the identity between equal CRSs."""

    def __init__(self, source: QgsCoordinateReferenceSystem, target: QgsCoordinateReferenceSystem) -> None:
        self.source, self.target = source, target
        self._transform = None if source == target else osr.CoordinateTransformation(osr_srs(source),
                                                                                      osr_srs(target))

    def point(self, x: float, y: float) -> Tuple[float, float]:
        if self._transform is None:
            return x, y
        out = self._transform.TransformPoint(x, y)
        return out[0], out[1]

    def geometry(self, geometry: QgsGeometry) -> Optional[QgsGeometry]:
        """A 2-D copy of ``geometry`` in the target CRS; None where it cannot be transformed (a coordinate
        outside the target's domain, or one that comes out not finite)."""
        flat = QgsGeometry(geometry.constGet().clone())
        flat.get().dropZValue()
        flat.get().dropMValue()
        if self._transform is None:
            return flat
        shape = ogr.CreateGeometryFromWkb(bytes(flat.asWkb()))
        try:
            if shape is None or shape.Transform(self._transform) != 0:
                return None
        except RuntimeError:
            return None
        data = bytes(shape.ExportToWkb(ogr.wkbNDR))
        if not wkb_is_finite(data):
            return None
        out = QgsGeometry()
        out.fromWkb(data)
        return out

    def wkb(self, data: bytes) -> Optional[QgsGeometry]:
        """``geometry`` of a WKB geometry."""
        geometry = QgsGeometry()
        geometry.fromWkb(data)
        return self.geometry(geometry)
