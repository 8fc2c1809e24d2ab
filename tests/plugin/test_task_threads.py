"""Dock runs after the task threads have ended: each run reads and writes in the right CRS.

In this test process (pytest-qgis), after a *Fill missing heights* dock run and the end of its pool thread,
QGIS's own ``QgsCoordinateTransform`` came out invalid and left geometries untransformed while reporting
success; the plugin reprojects with OSR since (``coho_qgis.reprojection``). The thread pool ends idle
threads after 30 s, here after 50 ms. The scenario leaves QGIS's PROJ state broken for the rest of its
process, so it runs in a process of its own."""

import os
import subprocess
import sys
import time

import pytest
from qgis.core import QgsCoordinateReferenceSystem, QgsGeometry, QgsPointXY, QgsProject, QgsVectorLayer
from qgis.PyQt.QtCore import QCoreApplication, QThreadPool

from tests.plugin.dock_wait import until_run_ended
from tests.plugin.test_build_city_graph import osm_layer
from tests.plugin.test_dock_workplace import choose


def idle(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        QCoreApplication.processEvents()
        time.sleep(0.02)


def run_in_dock(dock) -> str:
    task = dock.run()
    assert task is not None and task.waitForFinished(180000)
    until_run_ended(dock)
    return dock.log.toPlainText()


SCENARIO = "COHO_THREAD_SCENARIO"


def test_runs_after_the_pool_threads_ended_read_and_write_in_the_right_crs():
    """The scenario below, in a pytest process of its own."""
    here = f"{__file__}::test_scenario_runs_after_the_pool_threads_ended"
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", here],
                          env={**os.environ, SCENARIO: "1"}, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and "1 passed" in done.stdout, done.stdout[-3000:] + done.stderr[-2000:]


@pytest.mark.skipif(not os.environ.get(SCENARIO), reason="run in its own process by the test above")
def test_scenario_runs_after_the_pool_threads_ended(coho_provider, qgis_iface, helsinki_pbf, tmp_path):
    from qgis import processing
    from coho_qgis.gui.dock import CohoDock
    pool = QThreadPool.globalInstance()
    expiry = pool.expiryTimeout()

    def fresh_dock(tool):
        QgsProject.instance().removeAllMapLayers()
        roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
        QgsProject.instance().addMapLayers([roads, polygons])
        dock = CohoDock()
        choose(dock, tool)
        dock.roads.setLayer(roads)
        dock.buildings.setLayer(polygons)
        return dock, roads, polygons

    try:
        dock, _, _ = fresh_dock("coho:fillmissingheights")
        dock.output_widgets["OUTPUT"].setValue(str(tmp_path / "heights.gpkg"))
        assert "Added buildings with heights" in run_in_dock(dock)
        dock, roads, polygons = fresh_dock("coho:regeneratearea")
        blocks_file = tmp_path / "blocks.gpkg"
        processing.run("coho:buildcitygraph", {"ROADS": roads, "BUILDINGS": polygons,
                                               "OUTPUT_BLOCKS": str(blocks_file)})
        blocks = QgsVectorLayer(str(blocks_file), "blocks", "ogr")
        QgsProject.instance().addMapLayer(blocks)
        blocks.selectByIds([f.id() for f in blocks.getFeatures() if f["n_buildings"]][:3])
        dock.area.setLayer(blocks)
        dock.variants.setValue(2)
        assert "Added variant 1" in run_in_dock(dock)
        pool.setExpiryTimeout(50)
        for _ in range(2):                        # each time in a new pool thread
            idle(0.5)
            dock, roads, _ = fresh_dock("coho:buildcitygraph")
            log = run_in_dock(dock).splitlines()
            assert any(line.startswith("blocks: 65,") for line in log[-6:]), log[-6:]
            written = QgsProject.instance().mapLayersByName("blocks")[0].extent()
            assert written.width() < 1 and roads.extent().intersects(written), written.toString()
    finally:
        pool.setExpiryTimeout(expiry)
        QgsProject.instance().removeAllMapLayers()


#: (24.94, 60.16) and (24.95, 60.17) in each CRS, as QgsCoordinateTransform gives them in a fresh QGIS (mm)
EXPECTED = {"EPSG:32635": [(385665.683, 6671013.401), (386255.154, 6672109.476)],
            "EPSG:3067": [(385665.683, 6671013.401), (386255.154, 6672109.475)],
            "EPSG:3857": [(2776308.100, 8435446.601), (2777421.295, 8437684.161)]}


@pytest.mark.parametrize("epsg", sorted(EXPECTED))
def test_the_reprojection_agrees_with_qgis_and_refuses_what_cannot_be_mapped(qgis_iface, epsg):
    from coho_qgis.reprojection import Reprojection
    wgs84, target = QgsCoordinateReferenceSystem("EPSG:4326"), QgsCoordinateReferenceSystem(epsg)
    line = QgsGeometry.fromWkt("LineStringZ (24.94 60.16 5, 24.95 60.17 6)")
    ours = Reprojection(wgs84, target).geometry(line)
    assert not ours.constGet().is3D()
    for point, (x, y) in zip(ours.asPolyline(), EXPECTED[epsg]):
        assert point.distance(QgsPointXY(x, y)) < 0.002
    back = Reprojection(target, wgs84).geometry(ours)
    assert back.asPolyline()[0].distance(QgsPointXY(24.94, 60.16)) < 1e-9
    assert Reprojection(wgs84, wgs84).geometry(line).asWkt(2) == "LineString (24.94 60.16, 24.95 60.17)"
    assert Reprojection(wgs84, target).point(24.94, 60.16) == pytest.approx(EXPECTED[epsg][0], abs=0.002)
    assert Reprojection(wgs84, QgsCoordinateReferenceSystem("EPSG:32635")).geometry(
        QgsGeometry.fromWkt("Point (24.94 95)")) is None          # a latitude beyond the pole


def test_a_crs_without_an_epsg_code_is_read_from_its_wkt_and_a_crs_gdal_cannot_read_is_one_clear_error(qgis_iface):
    from qgis.core import QgsProcessingException
    from coho_qgis.qgis_io import transform
    wgs84 = QgsCoordinateReferenceSystem("EPSG:4326")
    custom = QgsCoordinateReferenceSystem.fromProj("+proj=tmerc +lat_0=0 +lon_0=26.3 +k=1 +x_0=400000 +y_0=0 "
                                                   "+ellps=GRS80 +units=m +no_defs")
    assert custom.isValid() and not custom.authid().startswith("EPSG:")
    x, y = transform(wgs84, custom).point(24.94, 60.16)
    assert 320000 < x < 340000 and 6660000 < y < 6680000              # easting first, in metres
    assert transform(custom, wgs84).point(x, y) == pytest.approx((24.94, 60.16), abs=1e-9)
    assert transform(wgs84, custom).geometry(QgsGeometry()) is None                  # a null geometry
    with pytest.raises(QgsProcessingException, match="cannot read the CRS"):
        transform(wgs84, QgsCoordinateReferenceSystem())
