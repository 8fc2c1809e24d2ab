"""Processing: coho:buildcitygraph on real OSM layers opened by QGIS."""

import pytest
from qgis.core import QgsProcessingException, QgsVectorLayer

from tests.conftest import digest


def run(params):
    from qgis import processing
    return processing.run("coho:buildcitygraph", params)


def osm_layer(path, name):
    layer = QgsVectorLayer(f"{path}|layername={name}", name, "ogr")
    assert layer.isValid()
    return layer


def test_build_city_graph_on_helsinki(coho_provider, helsinki_pbf, helsinki_graph):
    before = digest(helsinki_pbf)
    roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
    result = run({"ROADS": roads, "BUILDINGS": polygons, "OUTPUT_BLOCKS": "memory:", "OUTPUT_BUILDINGS": "memory:",
                  "OUTPUT_EDGES": "memory:"})
    blocks, buildings, edges = (result[k] for k in ("OUTPUT_BLOCKS", "OUTPUT_BUILDINGS", "OUTPUT_EDGES"))
    blocks = blocks if isinstance(blocks, QgsVectorLayer) else QgsVectorLayer(blocks)
    assert blocks.featureCount() == helsinki_graph.n_blocks           # the same as the engine's own reader
    assert blocks.crs().authid() == "EPSG:4326"                         # written in the input CRS
    assert {"block_id", "s_aspect", "s_area", "known"} <= set(blocks.fields().names())
    heights = [f["height"] for f in buildings.getFeatures() if f["height"] not in (None,) and f["height"] == f["height"]]
    assert len(heights) > 100
    assert edges.featureCount() == len(helsinki_graph.edges)
    assert digest(helsinki_pbf) == before


def test_roads_without_crs_are_refused(coho_provider):
    layer = QgsVectorLayer("LineString", "nocrs", "memory")
    assert layer.isValid()
    with pytest.raises(QgsProcessingException, match="CRS|empty"):
        run({"ROADS": layer, "OUTPUT_BLOCKS": "memory:"})


def test_empty_roads_layer_is_refused(coho_provider):
    layer = QgsVectorLayer("LineString?crs=EPSG:32618", "empty", "memory")
    with pytest.raises(QgsProcessingException, match="empty"):
        run({"ROADS": layer, "OUTPUT_BLOCKS": "memory:"})
