"""The QGIS reader as the command line's: kept buildings carry their input attributes into Complete layout's
output, and a feature far from the main data (a stray road in Tokyo) is left out with a warning."""

from collections import Counter

from qgis.core import (QgsFeature, QgsFeatureRequest, QgsGeometry, QgsPointXY, QgsProcessingFeedback,
                       QgsVectorLayer)

from tests.plugin.test_build_city_graph import osm_layer


class Recording(QgsProcessingFeedback):
    def __init__(self):
        super().__init__()
        self.warnings = []

    def pushWarning(self, text):
        self.warnings.append(text)
        super().pushWarning(text)


def _plain(value):
    from coho_qgis.qgis_io import plain_value
    return plain_value(value)


def test_complete_layout_keeps_every_input_building_with_its_attributes(coho_provider, helsinki_pbf, tiny_models,
                                                                        helsinki_graph):
    from qgis import processing
    from coho_qgis.processing.city_inputs import graph_of_sources
    from engine.graph.citygraph import PrepareOptions
    from engine.reading.osm_tags import DEFAULT_ROAD_CLASSES, building_source_id
    from engine.generation.schema import BUILDING_FIELDS, attribute_names
    folder = tiny_models[4]
    roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
    # the buildings the QGIS reader keeps (those with a usable polygon): as many as the command line's
    graph, _, _ = graph_of_sources(roads, polygons, None, PrepareOptions(), QgsProcessingFeedback(), "highway",
                                   DEFAULT_ROAD_CLASSES)
    assert len(graph.buildings) == len(helsinki_graph.buildings)
    assert [name for name, _ in graph.attribute_fields] == [name for name, _ in helsinki_graph.attribute_fields]
    assert sorted(graph.building_attributes, key=str) == sorted(helsinki_graph.building_attributes, key=str)
    # each building's source_id is its OSM id, as the command line gives it ("w" and the way id for a way)
    assert Counter(graph.building_source_ids) == Counter(helsinki_graph.building_source_ids)
    read = set(graph.building_source_ids)

    def source_id(feature):
        tags = {k: str(feature[k]) for k in ("osm_id", "osm_way_id") if _plain(feature[k]) is not None}
        return building_source_id(tags, feature.id())
    inputs = {source_id(f): f for f in polygons.getFeatures() if source_id(f) in read}
    layer = processing.run("coho:completelayout", {
        "ROADS": roads, "BUILDINGS": polygons, "BVAE_MODEL": str(folder / "bvae.pt"),
        "GMAE_MODEL": str(folder / "gmae.pt"), "STEPS": 2, "OUTPUT": "memory:"})["OUTPUT"]
    names = layer.fields().names()
    extra = names[len(BUILDING_FIELDS):]
    # the input fields under their own names (a collision with COHO's fields as engine.generation.schema names it)
    assert extra[:3] == attribute_names(["osm_id", "osm_way_id", "name"])[:3] or \
        {"osm_id", "osm_way_id", "building", "name"} <= set(extra)
    kept = [f for f in layer.getFeatures() if f["source"] in ("prior", "unassigned")]
    ids = {f["source_id"] for f in kept}
    # every building of the city graph is kept (prior in its block, unassigned in none), each part of a
    # multi-part one, also those whose attributes are long texts (a name, a website), each with its input
    # feature's attributes
    assert len(kept) == len(graph.buildings), (len(kept), len(graph.buildings))
    assert Counter(f["source_id"] for f in kept) == Counter(graph.building_source_ids)
    assert ids == set(inputs), (len(ids), len(inputs), sorted(set(inputs) - ids)[:10])
    assert sum(f["source"] == "unassigned" for f in kept) == int((graph.building_block < 0).sum())
    named = 0
    for f in kept:
        source = inputs[f["source_id"]]
        for field in ("osm_id", "osm_way_id", "building", "name", "amenity"):
            assert _plain(f[field]) == _plain(source[field]), (field, f["source_id"])
        named += _plain(f["name"]) is not None
    assert named > 0
    generated = [f for f in layer.getFeatures() if f["source"] == "generated"]
    assert all(_plain(f["osm_id"]) is None for f in generated)


def _roads_copy(helsinki_pbf, stray: bool):
    roads = osm_layer(helsinki_pbf, "lines")
    copy = roads.materialize(QgsFeatureRequest())
    if stray:
        feature = QgsFeature(copy.fields())
        feature.setGeometry(QgsGeometry.fromPolylineXY([QgsPointXY(139.700, 35.680), QgsPointXY(139.710, 35.685)]))
        feature["highway"] = "residential"
        assert copy.dataProvider().addFeatures([feature])[0]
        copy.updateExtents()
    return copy


def test_a_stray_road_far_away_changes_neither_the_crs_nor_the_blocks(qgis_processing, helsinki_pbf):
    from coho_qgis.processing.city_inputs import graph_of_sources
    from engine.graph.citygraph import PrepareOptions
    polygons = osm_layer(helsinki_pbf, "multipolygons")
    results = []
    for stray in (False, True):
        feedback = Recording()
        graph, working, _ = graph_of_sources(_roads_copy(helsinki_pbf, stray), polygons, None, PrepareOptions(),
                                             feedback, "highway", ["residential", "tertiary", "secondary",
                                                                   "primary", "unclassified", "living_street"])
        results.append((graph, working, feedback.warnings))
    (plain, plain_crs, plain_warnings), (strayed, strayed_crs, warnings) = results
    assert not plain_warnings
    assert plain_crs == strayed_crs                                    # Helsinki's UTM zone, not Tokyo's
    assert strayed.n_blocks == plain.n_blocks
    assert [round(b.area, 3) for b in strayed.blocks] == [round(b.area, 3) for b in plain.blocks]
    assert len(strayed.buildings) == len(plain.buildings)
    assert strayed.building_source_ids == plain.building_source_ids
    assert strayed.building_attributes == plain.building_attributes
    assert len(warnings) == 1 and warnings[0].startswith("1 features far") and "1 roads" in warnings[0]
    assert "139.7" in warnings[0] and "km away" in warnings[0]
