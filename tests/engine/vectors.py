"""Small vector files made for tests with OGR."""

from __future__ import annotations

from typing import Dict, List, Optional, Sequence

from osgeo import ogr, osr
from shapely.geometry.base import BaseGeometry


def write_layer(path: str, geometries: Sequence[BaseGeometry], epsg: Optional[int] = 32618,
                fields: Optional[Dict[str, List]] = None, driver: str = "GPKG", name: str = "layer") -> str:
    """One layer of the given geometries (their type taken from the first) and string/real fields."""
    data = ogr.GetDriverByName(driver).CreateDataSource(path)
    srs = None
    if epsg is not None:
        srs = osr.SpatialReference()
        srs.ImportFromEPSG(epsg)
        srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    kind = ogr.CreateGeometryFromWkb(geometries[0].wkb).GetGeometryType() if geometries else ogr.wkbLineString
    layer = data.CreateLayer(name, srs, kind)
    fields = fields or {}
    for key, values in fields.items():
        layer.CreateField(ogr.FieldDefn(key, ogr.OFTReal if isinstance(values[0], float) else ogr.OFTString))
    for i, geometry in enumerate(geometries):
        feature = ogr.Feature(layer.GetLayerDefn())
        feature.SetGeometry(ogr.CreateGeometryFromWkb(geometry.wkb))
        for key, values in fields.items():
            feature.SetField(key, values[i])
        layer.CreateFeature(feature)
    data = None
    return path


def grid_roads(n: int = 4, spacing: float = 100.0, x0: float = 600000.0, y0: float = 4500000.0,
               overhang: float = 10.0):
    """An n x n street grid of LineStrings in metres (UTM 18N), i.e. (n-1)^2 blocks.

    Streets run ``overhang`` metres past the last crossing, as real ones do.
    """
    from shapely.geometry import LineString
    lo, hi = -overhang, (n - 1) * spacing + overhang
    lines = [LineString([(x0 + i * spacing, y0 + lo), (x0 + i * spacing, y0 + hi)]) for i in range(n)]
    lines += [LineString([(x0 + lo, y0 + i * spacing), (x0 + hi, y0 + i * spacing)]) for i in range(n)]
    return lines


def grid_city_sources(folder) -> tuple:
    """(roads, buildings): a 5-street grid (4 x 4 blocks) and a 7 m house in every other block, as two
    GeoPackages in ``folder``."""
    from shapely.geometry import box
    roads = write_layer(str(folder / "roads.gpkg"), grid_roads(n=5))
    houses = [box(600000 + 100 * i + 20, 4500000 + 100 * j + 20, 600000 + 100 * i + 45, 4500000 + 100 * j + 40)
              for i in range(4) for j in range(4) if (i + j) % 2 == 0]
    return roads, write_layer(str(folder / "buildings.gpkg"), houses, fields={"height": ["7"] * len(houses)})
