"""The local metric working CRS: the UTM zone of the data, unless the data is already in metres."""

from __future__ import annotations

from typing import Tuple

from osgeo import osr

from ..common.errors import InputError

osr.UseExceptions()

WGS84_WKT = osr.SRS_WKT_WGS84_LAT_LONG


def srs_from_user(text: str) -> osr.SpatialReference:
    """An SRS from 'EPSG:NNNN', WKT or PROJ text; clear error if it cannot be read."""
    srs = osr.SpatialReference()
    try:
        srs.SetFromUserInput(text)
    except RuntimeError as err:
        raise InputError(f"cannot read the CRS {text!r}: {err}") from err
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return srs


def utm_epsg(lon: float, lat: float) -> int:
    """EPSG code of the WGS 84 UTM zone that holds (lon, lat)."""
    zone = int((lon + 180.0) // 6.0) % 60 + 1
    return (32600 if lat >= 0 else 32700) + zone


def is_metric_local(srs: osr.SpatialReference) -> bool:
    """True for a projected CRS in metres that keeps areas and lengths (not Web Mercator)."""
    if not srs.IsProjected() or abs(srs.GetLinearUnits() - 1.0) > 1e-9:
        return False
    projection = (srs.GetAttrValue("PROJECTION") or "").lower()
    return "mercator" not in projection or "transverse" in projection


def lonlat_of(srs: osr.SpatialReference, x: float, y: float) -> Tuple[float, float]:
    """Longitude and latitude of a point given in ``srs``."""
    wgs84 = srs_from_user("EPSG:4326")
    lon, lat, _ = osr.CoordinateTransformation(srs, wgs84).TransformPoint(x, y)
    return lon, lat


def choose_working_crs(source: osr.SpatialReference, centre_xy: Tuple[float, float]) -> osr.SpatialReference:
    """The source CRS if it is already local and metric, else the UTM zone at ``centre_xy``."""
    if is_metric_local(source):
        working = source.Clone()
    else:
        lon, lat = lonlat_of(source, *centre_xy)
        if not (-180.0 <= lon <= 180.0 and -84.0 <= lat <= 84.0):
            raise InputError(f"the data centre ({lon:.3f}, {lat:.3f}) is no longitude / latitude inside the UTM zones "
                             f"(84 S to 84 N): is the layer's CRS right?")
        working = srs_from_user(f"EPSG:{utm_epsg(lon, lat)}")
    working.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return working


def label(text: str) -> str:
    """A short human label of a CRS given as 'EPSG:N' or WKT."""
    if text.startswith("EPSG:"):
        return text
    srs = srs_from_user(text)
    return f"{srs.GetName()} ({srs.ExportToProj4().strip()})"


def describe(srs: osr.SpatialReference) -> str:
    """'EPSG:NNNN' where the CRS has an EPSG code, else its WKT."""
    if srs.GetAuthorityName(None) == "EPSG" and srs.GetAuthorityCode(None):
        return f"EPSG:{srs.GetAuthorityCode(None)}"
    return srs.ExportToWkt()
