"""The dock as a place to work (issue 24): each control reaches its parameter, shown for the tools that have
it; outputs go to a temporary layer or a file (Processing's own destination widgets), a file output is
added styled; the Buildings box takes the project's buildings layer; the help names the OSM layers to pick
and explains the confidence field."""

from qgis.core import QgsGraduatedSymbolRenderer, QgsProcessingContext, QgsProject, QgsVectorLayer

from tests.plugin.dock_wait import until_run_ended
from tests.plugin.test_build_city_graph import osm_layer


def shown(dock, widget) -> bool:
    label = dock.form.labelForField(widget)
    return not widget.isHidden() and (label is None or not label.isHidden())


def choose(dock, tool):
    dock.tool.setCurrentIndex(dock.tool.findData(tool))


def test_the_controls_follow_the_tool_and_reach_its_parameters(coho_provider, qgis_iface, helsinki_pbf):
    from coho_qgis.gui.dock import CohoDock
    from engine.graph.assign import KNOWN_POLICIES
    roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
    QgsProject.instance().addMapLayers([roads])
    try:
        dock = CohoDock()
        assert dock.buildings.currentLayer() is None
        QgsProject.instance().addMapLayers([polygons])        # an OSM file's buildings: taken by the box
        assert dock.buildings.currentLayer() is polygons
        result = QgsVectorLayer("Polygon?crs=EPSG:4326&field=height:double", "layout", "memory")
        result.setCustomProperty("coho/result", True)
        dock.buildings.setLayer(None)
        QgsProject.instance().addMapLayers([result])          # a COHO result is never taken
        assert dock.buildings.currentLayer() is None
        dock.buildings.setLayer(polygons)
        text = dock.help.text()
        assert "'lines'" in text and "'multipolygons'" in text and "confidence" in text and "0 to 1" in text
        assert "kept buildings have 1" in text
        assert not dock.windowIcon().isNull()
        visible = {}
        for tool in ("coho:completelayout", "coho:generatelayout", "coho:fillmissingheights", "coho:buildcitygraph"):
            choose(dock, tool)
            visible[tool] = {name for name, widget in dock.rows if shown(dock, widget)}
            assert set(dock.output_widgets) == {o for o in ("OUTPUT", "OUTPUT_BLOCKS", "OUTPUT_BUILDINGS",
                                                             "OUTPUT_EDGES", "OUTPUT_GRAPH")
                                                if dock.algorithm_of(tool).parameterDefinition(o) is not None}
        assert "PRIOR_FRACTION" in visible["coho:generatelayout"] and "PRIOR_FRACTION" not in visible[
            "coho:completelayout"]
        for tool in visible:
            assert {"BLOCKS", "MIN_AREA", "MAX_AREA", "EMPTY_BLOCKS"} <= visible[tool], tool
        for tool in ("coho:completelayout", "coho:generatelayout"):
            assert {"FILL_OPEN_SPACE", "FILL_HEIGHTS", "TYPICAL_HEIGHT", "STEPS", "GMAE_MODEL",
                    "BVAE_MODEL"} <= visible[tool]
        assert "TYPICAL_HEIGHT" not in visible["coho:fillmissingheights"] | visible["coho:buildcitygraph"]
        assert "STEPS" not in visible["coho:fillmissingheights"] | visible["coho:buildcitygraph"]
        assert "OUTPUT_GRAPH" in dock.output_widgets and dock.output_widgets["OUTPUT_GRAPH"].outputIsSkipped()
        # the style city: its rows by its source
        choose(dock, "coho:generatelayout")
        assert not shown(dock, dock.style_file) and not shown(dock, dock.style_roads)
        dock.style_mode.setCurrentIndex(dock.style_mode.findData("layers"))
        assert shown(dock, dock.style_roads) and shown(dock, dock.style_buildings) and not shown(dock, dock.style_file)
        dock.style_roads.setLayer(roads)
        dock.style_buildings.setLayer(polygons)
        dock.min_area.setValue(800.0)
        dock.max_area.setValue(50000.0)
        dock.empty_blocks.setCurrentIndex(KNOWN_POLICIES.index("unknown"))
        dock.prior_fraction.setValue(0.25)
        assert dock.parameters(dock.algorithm_of())["TYPICAL_HEIGHT"] == 0.0           # 0: from the models
        dock.typical_height.setValue(1.0)                  # below the least typical height: none
        assert dock.parameters(dock.algorithm_of())["TYPICAL_HEIGHT"] == 0.0 and dock.calibrate_heights.isEnabled()
        dock.typical_height.setValue(16.5)                 # the typical height replaces the calibration
        assert not dock.calibrate_heights.isEnabled()
        dock.fill_open_space.setChecked(True)
        dock.blocks.setLayer(polygons)
        params = dock.parameters(dock.algorithm_of())
        assert params["MIN_AREA"] == 800.0 and params["MAX_AREA"] == 50000.0 and params["PRIOR_FRACTION"] == 0.25
        assert params["EMPTY_BLOCKS"] == KNOWN_POLICIES.index("unknown") and params["FILL_OPEN_SPACE"] is True
        assert params["TYPICAL_HEIGHT"] == 16.5
        assert params["STYLE_ROADS"] is roads and params["STYLE_BUILDINGS"] is polygons and "STYLE_CITY" not in params
        assert params["BLOCKS"] is polygons and params["OUTPUT"].sink.staticValue() == "TEMPORARY_OUTPUT"
        dock.style_mode.setCurrentIndex(dock.style_mode.findData("file"))
        dock.style_file.setFilePath("/data/style.gpkg")
        params = dock.parameters(dock.algorithm_of())
        assert params["STYLE_CITY"] == "/data/style.gpkg" and "STYLE_ROADS" not in params
        choose(dock, "coho:completelayout")                   # Complete has no prior fraction, no style
        params = dock.parameters(dock.algorithm_of())
        assert "PRIOR_FRACTION" not in params and "STYLE_CITY" not in params and params["FILL_HEIGHTS"] is True
    finally:
        QgsProject.instance().removeAllMapLayers()


def test_the_dock_writes_a_file_and_adds_it_styled(coho_provider, qgis_iface, helsinki_pbf, tmp_path):
    from coho_qgis.gui.dock import CohoDock
    roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
    QgsProject.instance().addMapLayers([roads, polygons])
    try:
        dock = CohoDock()
        choose(dock, "coho:fillmissingheights")
        dock.roads.setLayer(roads)
        dock.buildings.setLayer(polygons)
        out = tmp_path / "heights.gpkg"
        dock.output_widgets["OUTPUT"].setValue(str(out))
        task = dock.run()
        assert task is not None and task.waitForFinished(120000)
        until_run_ended(dock)
        layer = QgsProject.instance().mapLayersByName("buildings with heights")[0]
        assert layer.source().split("|")[0] == str(out) and layer.featureCount() > 400
        assert isinstance(layer.renderer(), QgsGraduatedSymbolRenderer)
        assert (tmp_path / "heights.qml").exists()
        assert f"Added buildings with heights: {layer.featureCount()} features ({out})" in dock.log.toPlainText()
    finally:
        QgsProject.instance().removeAllMapLayers()


def test_the_dock_regenerates_the_selected_blocks_in_variants(coho_provider, qgis_iface, helsinki_pbf, tmp_path):
    """Issue 27: blocks selected on the map, Regenerate area from the dock, each variant added styled."""
    from qgis import processing
    from coho_qgis.gui.dock import CohoDock
    roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
    blocks_file = tmp_path / "blocks.gpkg"
    processing.run("coho:buildcitygraph", {"ROADS": roads, "BUILDINGS": polygons, "OUTPUT_BLOCKS": str(blocks_file)})
    blocks = QgsVectorLayer(str(blocks_file), "blocks", "ogr")
    QgsProject.instance().addMapLayers([roads, polygons, blocks])
    try:
        blocks.selectByIds([f.id() for f in blocks.getFeatures() if f["n_buildings"] and f["n_buildings"] > 0][:5])
        dock = CohoDock()
        choose(dock, "coho:regeneratearea")
        assert shown(dock, dock.area) and shown(dock, dock.variants) and not shown(dock, dock.prior_fraction)
        dock.roads.setLayer(roads)
        dock.buildings.setLayer(polygons)
        dock.area.setLayer(blocks)
        dock.variants.setValue(2)
        params = dock.parameters(dock.algorithm_of())       # the output left as it starts: a temporary file
        assert params["AREA"].selectedFeaturesOnly and params["VARIANTS"] == 2
        context = QgsProcessingContext()
        context.setProject(QgsProject.instance())
        assert dock.algorithm_of().checkParameterValues(params, context) == (True, "")
        task = dock.run()
        assert task is not None and task.waitForFinished(180000)
        until_run_ended(dock)
        added = [QgsProject.instance().mapLayersByName(f"variant {k}") for k in (1, 2)]
        assert all(len(a) == 1 for a in added) and not QgsProject.instance().mapLayersByName("variant 3"), dock.log.toPlainText()[-600:]
        for (layer,) in added:
            assert layer.source().split("|")[0].endswith(".gpkg") and layer.featureCount() > 400
            assert isinstance(layer.renderer(), QgsGraduatedSymbolRenderer)
        assert "Added variant 2:" in dock.log.toPlainText()
    finally:
        QgsProject.instance().removeAllMapLayers()


def test_a_result_layer_name_the_project_holds_already_is_numbered(qgis_iface):
    from coho_qgis.gui.dock import unique_layer_name
    try:
        assert unique_layer_name("generated layout") == "generated layout"
        for name in ("generated layout", "generated layout (2)", "variant 1"):
            QgsProject.instance().addMapLayer(QgsVectorLayer("Polygon?crs=EPSG:4326", name, "memory"))
        assert unique_layer_name("generated layout") == "generated layout (3)"
        assert unique_layer_name("variant 1") == "variant 1 (2)"
        assert unique_layer_name("variant 2") == "variant 2"
    finally:
        QgsProject.instance().removeAllMapLayers()
