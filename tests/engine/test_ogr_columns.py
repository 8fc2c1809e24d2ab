"""Reading OGR layers (engine/reading/ogr_columns.py): the Arrow stream gives what per-feature reading gives on
the layers it serves. (The GeoPackage side, read back from files the engine writes: tests/engine/test_gpkg.py.)"""

from __future__ import annotations


def test_osm_rows_through_arrow_equal_per_feature_reading(helsinki_pbf):
    """An OSM file read through GDAL's Arrow stream gives the rows that reading it feature by feature
    gives (values and their types, WKB, ids), with the reader's attribute filter and a spatial filter."""
    from osgeo import gdal
    from engine.reading.ogr_columns import feature_rows
    from engine.reading.osm_tags import POLYGON_FIELDS
    from engine.reading.ogr_layers import field_index

    def rows(arrow, window=None):
        dataset = gdal.OpenEx(helsinki_pbf, gdal.OF_VECTOR)
        layer = dataset.GetLayerByName("multipolygons")
        definition = layer.GetLayerDefn()
        names = {key: definition.GetFieldDefn(i).GetName() for key, i in field_index(layer, *POLYGON_FIELDS).items()}
        layer.SetAttributeFilter("building IS NOT NULL OR landuse IS NOT NULL OR leisure IS NOT NULL")
        if window:
            layer.SetSpatialFilterRect(*window)
        layer.ResetReading()
        return [(values, [type(v) for v in values.values()], data, fid)
                for values, data, fid in feature_rows(layer, names, arrow=arrow)]

    every = rows(True)
    assert len(every) > 400 and "osm_id" in every[0][0] and any(r[0]["other_tags"] for r in every)
    assert every == rows(False)
    window = (24.93, 60.165, 24.94, 60.17)
    part = rows(True, window)
    assert 0 < len(part) < len(every) and part == rows(False, window)
