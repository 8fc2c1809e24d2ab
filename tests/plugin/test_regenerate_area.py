"""Issue 27 in QGIS: *Regenerate area* redesigns the blocks of an area (a polygon layer, or the blocks the user
selected) in variants written into one GeoPackage, every other building kept. Real data: Helsinki, with the
shipped models."""

from osgeo import ogr
from qgis.core import (QgsFeature, QgsGeometry, QgsProcessingException,
                       QgsProcessingFeatureSourceDefinition, QgsProject, QgsVectorLayer)
import pytest

from tests.plugin.test_trusted_layouts import Log, helsinki, provider, run_tool  # noqa: F401 (fixtures)


def rows_of(path, layer):
    data = ogr.Open(path)
    return [(f.GetField("source"), f.GetField("source_id"), f.GetField("block_id"),
             f.GetGeometryRef().ExportToWkb()) for f in data.GetLayerByName(layer)]


def test_regenerate_area_writes_variants_and_keeps_every_other_building(provider, helsinki, tmp_path):  # noqa: F811
    blocks = tmp_path / "graph.gpkg"
    run_tool("coho:buildcitygraph", {**helsinki, "OUTPUT_BLOCKS": str(blocks)})
    layer = QgsVectorLayer(str(blocks), "blocks", "ogr")
    QgsProject.instance().addMapLayer(layer)
    try:
        occupied = [f.id() for f in layer.getFeatures() if f["n_buildings"] and f["n_buildings"] > 0]
        layer.selectByIds(occupied[:6])
        out = str(tmp_path / "variants.gpkg")
        log = Log()
        area = QgsProcessingFeatureSourceDefinition(layer.id(), selectedFeaturesOnly=True)
        result = run_tool("coho:regeneratearea", {**helsinki, "AREA": area, "VARIANTS": 2, "SEED": 4,
                                                  "OUTPUT_VARIANTS": out}, log)
        assert result["OUTPUT_VARIANTS"] == out
        first, second = rows_of(out, "buildings"), rows_of(out, "buildings_2")
        kept = [r for r in first if r[0] != "generated"]
        assert sorted(r[1] for r in kept) == sorted(r[1] for r in second if r[0] != "generated")
        made = {r[2] for r in first if r[0] == "generated"}
        assert made and len(made) <= 6
        assert [r[3] for r in first if r[0] == "generated"] != [r[3] for r in second if r[0] == "generated"]
        assert any(line.startswith("Regenerated ") and "in 2 variants" in line for line in log.lines)
        layer.removeSelection()
        with pytest.raises(QgsProcessingException, match="holds no polygon"):
            run_tool("coho:regeneratearea", {**helsinki, "AREA": area, "OUTPUT_VARIANTS": str(tmp_path / "none.gpkg")})
        # a polygon beyond the pole cannot be mapped: refused, not left out of the area
        beyond = QgsVectorLayer("Polygon?crs=EPSG:4326", "beyond", "memory")
        feature = QgsFeature()
        feature.setGeometry(QgsGeometry.fromWkt("Polygon ((24.9 95, 25 95, 25 96, 24.9 95))"))
        beyond.dataProvider().addFeatures([feature])
        with pytest.raises(QgsProcessingException, match="1 of the area's polygons cannot be transformed"):
            run_tool("coho:regeneratearea", {**helsinki, "AREA": beyond, "OUTPUT_VARIANTS": str(tmp_path / "no.gpkg")})
        assert not (tmp_path / "no.gpkg").exists()
    finally:
        QgsProject.instance().removeMapLayer(layer.id())
