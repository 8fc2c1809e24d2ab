"""Runs inside a real QGIS window (``qgis --code``, started by ``test_dock_session.py``): the COHO dock in one
QGIS session.

Build city graph, Complete layout, Generate layout (with the Tool box switched to another tool while it
runs), Complete layout and Generate layout again on Helsinki (five runs in a row), then two Generate layout runs on Queens Village cancelled during the generation
steps and during decoding, and a Complete layout of Queens Village cancelled while it encodes the existing
blocks (the first stage of completion). QGIS's task thread pool is held to one thread, so every run reuses the thread
of the one before (the case that crashed: ``coho_qgis.threads``). Writes what happened as JSON to
``COHO_SESSION_REPORT`` and quits QGIS; a crash or a hang leaves the report without ``"done"``.
"""

import json
import os
import sys
import time

from qgis.core import QgsProject, QgsVectorLayer
from qgis.PyQt.QtCore import QThreadPool, QTimer
from qgis.utils import iface, plugins

REPORT = os.environ["COHO_SESSION_REPORT"]
HELSINKI = os.environ["COHO_HELSINKI"]
QUEENS = os.environ["COHO_QUEENS"]
state = {"runs": [], "cancels": [], "errors": []}
layers = {}                                        # the session's layers by name (not in the JSON report)
#: the main thread's heartbeat: a tick every 20 ms; the longest gap between two ticks is how long the
#: window could not respond (the Python slots of the window wait for the same interpreter)
beat = {"last": time.monotonic(), "longest": 0.0}


def tick() -> None:
    now = time.monotonic()
    beat["longest"] = max(beat["longest"], now - beat["last"])
    beat["last"] = now


heartbeat = QTimer()
heartbeat.timeout.connect(tick)
heartbeat.start(20)


def save() -> None:
    with open(REPORT, "w", encoding="utf-8") as handle:
        json.dump(state, handle, indent=1)


def layer_counts():
    return sorted((layer.name(), layer.featureCount()) for layer in QgsProject.instance().mapLayers().values())


def guarded(step):
    def run(*args):
        try:
            step(*args)
        except Exception as err:  # noqa: BLE001  (any failure must end the session)
            state["errors"].append(f"{step.__name__}: {type(err).__name__}: {err}")
            finish()
    return run


def wait_for(dock, then, limit_s: float = 180.0) -> None:
    """Call ``then`` once the dock's run has ended (polled on the main thread)."""
    started = time.monotonic()

    def poll():
        if dock.current is not None and time.monotonic() - started < limit_s:
            return QTimer.singleShot(50, guarded(poll))
        then()
    QTimer.singleShot(50, guarded(poll))


@guarded
def start() -> None:
    QThreadPool.globalInstance().setMaxThreadCount(1)
    plugin = plugins.get("coho_qgis")
    if plugin is None:
        state["errors"].append("the coho_qgis plugin is not loaded")
        return finish()
    roads = QgsVectorLayer(f"{HELSINKI}|layername=lines", "roads", "ogr")
    buildings = QgsVectorLayer(f"{HELSINKI}|layername=multipolygons", "osm polygons", "ogr")
    QgsProject.instance().addMapLayers([buildings, roads])
    plugin.action.setChecked(True)
    dock = plugin.dock
    dock.roads.setLayer(roads)
    dock.buildings.setLayer(buildings)
    # Build city graph first: it imported scipy's pybind11 module on its task thread, and the next
    # Complete layout crashed QGIS (``threads.GRAPH_MODULES``)
    state["plan"] = [("coho:buildcitygraph", None), ("coho:completelayout", None),
                     ("coho:generatelayout", "coho:buildcitygraph"), ("coho:completelayout", None),
                     ("coho:generatelayout", None)]
    next_run(dock)                                 # at once: the imports ahead (``threads.preload``) go on


def next_run(dock) -> None:
    if len(state["runs"]) == len(state["plan"]):
        return regenerate_run(dock)
    tool, switch_to = state["plan"][len(state["runs"])]
    dock.tool.setCurrentIndex(dock.tool.findData(tool))
    before = layer_counts()
    torch_loaded = "torch" in sys.modules
    beat["longest"], beat["last"] = 0.0, time.monotonic()
    begun = time.monotonic()
    if dock.run() is None:
        state["errors"].append(f"{tool} did not start: {dock.log.toPlainText()[-300:]}")
        return finish()
    if switch_to:                                  # change the controls while the run goes on
        dock.tool.setCurrentIndex(dock.tool.findData(switch_to))

    def ended():
        state["runs"].append({"tool": tool, "seconds": time.monotonic() - begun, "before": before,
                              "after": layer_counts(), "log": dock.log.toPlainText().splitlines()[-3:],
                              "torch_loaded_before": torch_loaded, "longest_pause_s": beat["longest"]})
        save()
        next_run(dock)
    wait_for(dock, guarded(ended))


def regenerate_run(dock) -> None:
    """Five occupied blocks selected in the blocks layer that Build city graph added, regenerated in two
    variants; records each added layer's 2D and 3D renderer."""
    blocks = QgsProject.instance().mapLayersByName("blocks")[0]
    chosen = [f.id() for f in blocks.getFeatures() if f["n_buildings"] and f["n_buildings"] > 0][:5]
    blocks.selectByIds(chosen)
    dock.tool.setCurrentIndex(dock.tool.findData("coho:regeneratearea"))
    dock.area.setLayer(blocks)
    dock.area_selected.setChecked(True)
    dock.variants.setValue(2)
    before = layer_counts()
    begun = time.monotonic()
    if dock.run() is None:
        state["errors"].append(f"Regenerate area did not start: {dock.log.toPlainText()[-300:]}")
        return finish()

    def ended():
        styles = {}
        for name in ("variant 1", "variant 2"):
            for layer in QgsProject.instance().mapLayersByName(name):
                renderer_3d = layer.renderer3D()
                styles[name] = [layer.renderer().type(), renderer_3d.type() if renderer_3d else None]
        state["regenerate"] = {"selected": len(chosen), "seconds": time.monotonic() - begun, "before": before,
                               "after": layer_counts(), "styles": styles,
                               "log": dock.log.toPlainText().splitlines()[-3:]}
        save()
        cancel_runs(dock)
    wait_for(dock, guarded(ended))


def cancel_runs(dock) -> None:
    queens = QgsVectorLayer(f"{QUEENS}|layername=lines", "queens roads", "ogr")
    queens_buildings = QgsVectorLayer(f"{QUEENS}|layername=multipolygons", "queens polygons", "ogr")
    QgsProject.instance().addMapLayers([queens, queens_buildings])
    dock.roads.setLayer(queens)
    layers["queens buildings"] = queens_buildings
    state["cancel_plan"] = [("generation step", "coho:generatelayout", None),
                            ("decoding", "coho:generatelayout", None),
                            ("encoding blocks", "coho:completelayout", "queens buildings")]
    next_cancel(dock)


def next_cancel(dock) -> None:
    if len(state["cancels"]) == len(state["cancel_plan"]):
        return finish()
    stage, tool, buildings = state["cancel_plan"][len(state["cancels"])]
    dock.tool.setCurrentIndex(dock.tool.findData(tool))
    dock.buildings.setLayer(layers.get(buildings))
    before = layer_counts()
    record = {"stage": stage, "tool": tool, "texts": []}
    if dock.run() is None:
        state["errors"].append(f"the cancelled run did not start: {dock.log.toPlainText()[-300:]}")
        return finish()
    run = dock.current

    def on_stage(text):                            # queued to the main thread, as the dock's own slot
        record["texts"].append(text)
        if text.startswith(stage) and run.cancelled_at is None:
            record["progress_at_cancel"] = dock.progress.value()
            dock.cancel()
    run.feedback.stage.connect(on_stage)

    def ended():
        record.update(cancelled=run.cancelled_at is not None,
                      seconds=(run.ended - run.cancelled_at) if run.cancelled_at and run.ended else None,
                      before=before, after=layer_counts(), log=dock.log.toPlainText().splitlines()[-2:])
        state["cancels"].append(record)
        save()
        next_cancel(dock)
    wait_for(dock, guarded(ended))


def finish() -> None:
    state["done"] = True
    save()
    QgsProject.instance().setDirty(False)         # no "save the project?" question on exit
    QTimer.singleShot(300, iface.actionExit().trigger)
    QTimer.singleShot(5000, lambda: os._exit(0))


QTimer.singleShot(1000, start)
