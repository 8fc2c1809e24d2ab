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


def test_snap_joins_road_pieces_cut_at_a_tile_edge(coho_provider):
    """A street cut in two 0.6 m apart (as vector tiles cut roads) merges two blocks into one face; SNAP 1 m
    joins the pieces again, as the command line's --snap does."""
    from qgis.core import QgsFeature, QgsGeometry, QgsPointXY
    x0, y0 = 600000.0, 4500000.0
    lines = [[(x0 + x, y0 - 10), (x0 + x, y0 + 310)] for x in (0, 200, 300)]
    lines += [[(x0 - 10, y0 + y), (x0 + 310, y0 + y)] for y in (0, 100, 200, 300)]
    lines += [[(x0 + 100, y0 - 10), (x0 + 100, y0 + 149.7)], [(x0 + 100, y0 + 150.3), (x0 + 100, y0 + 310)]]
    layer = QgsVectorLayer("LineString?crs=EPSG:32618&field=highway:string", "tiles", "memory")
    features = []
    for points in lines:
        feature = QgsFeature(layer.fields())
        feature.setGeometry(QgsGeometry.fromPolylineXY([QgsPointXY(x + 0.0, y + 0.0) for x, y in points]))
        feature["highway"] = "residential"
        features.append(feature)
    assert layer.dataProvider().addFeatures(features)[0]
    counts = {snap: run({"ROADS": layer, "SNAP": snap, "OUTPUT_BLOCKS": "memory:"})["OUTPUT_BLOCKS"].featureCount()
              for snap in (0.0, 1.0)}
    assert counts == {0.0: 8, 1.0: 9}, counts
