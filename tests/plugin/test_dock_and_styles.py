"""The dock runs the Processing tool as a task and adds styled layers; the building style itself."""

from qgis.core import QgsGraduatedSymbolRenderer, QgsProject, QgsVectorLayer

from tests.plugin.dock_wait import until_run_ended
from tests.plugin.test_build_city_graph import osm_layer


def test_building_style_colours_and_extrudes_by_height():
    from coho_qgis.styles import style_buildings, two_and_a_half_d
    layer = QgsVectorLayer("Polygon?crs=EPSG:32618&field=height:double", "b", "memory")
    style_buildings(layer)
    assert isinstance(layer.renderer(), QgsGraduatedSymbolRenderer)
    assert '"height"' in layer.renderer().classAttribute() and len(layer.renderer().ranges()) == 7
    assert layer.renderer3D() is not None
    two_and_a_half_d(layer)
    assert layer.renderer().type() == "25dRenderer"
    plain = QgsVectorLayer("Polygon?crs=EPSG:32618&field=name:string", "p", "memory")
    before = plain.renderer().type()
    style_buildings(plain)
    assert plain.renderer().type() == before


def test_dock_runs_the_tool_in_a_task_and_adds_layers(coho_provider, qgis_iface, helsinki_pbf):
    from coho_qgis.gui.dock import CohoDock
    roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
    QgsProject.instance().addMapLayers([roads, polygons])
    try:
        dock = CohoDock()
        dock.tool.setCurrentIndex(dock.tool.findData("coho:buildcitygraph"))
        dock.roads.setLayer(roads)
        dock.buildings.setLayer(polygons)
        task = dock.run()
        assert task is not None and not dock.run_button.isEnabled()
        assert task.waitForFinished(120000)
        until_run_ended(dock)
        names = {layer.name() for layer in QgsProject.instance().mapLayers().values()}
        assert {"blocks", "buildings", "edges"} <= names
        buildings = QgsProject.instance().mapLayersByName("buildings")[0]
        assert isinstance(buildings.renderer(), QgsGraduatedSymbolRenderer)
        assert "Added blocks" in dock.log.toPlainText()
    finally:
        QgsProject.instance().removeAllMapLayers()


def test_a_cancelled_task_adds_nothing(coho_provider, qgis_iface, helsinki_pbf):
    from coho_qgis.gui.dock import CohoDock
    roads = osm_layer(helsinki_pbf, "lines")
    QgsProject.instance().addMapLayers([roads])
    try:
        before = set(QgsProject.instance().mapLayers())
        dock = CohoDock()
        dock.tool.setCurrentIndex(dock.tool.findData("coho:generatelayout"))
        dock.roads.setLayer(roads)
        task = dock.run()
        assert task is not None and dock.cancel_button.isEnabled()
        dock.cancel()
        assert task.waitForFinished(120000)
        until_run_ended(dock)
        assert dock.run_button.isEnabled() and not dock.cancel_button.isEnabled()
        assert set(QgsProject.instance().mapLayers()) == before          # no partial result layer
        assert "Generate layout cancelled; nothing was added." in dock.log.toPlainText()
    finally:
        QgsProject.instance().removeAllMapLayers()
