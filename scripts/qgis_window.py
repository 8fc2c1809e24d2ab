"""Runs inside a real QGIS window (``qgis --code``): the installed plugin's dock completes the demo city.

Started by ``scripts/qgis_window.sh`` (``make screenshots``) in a fresh profile where the plugin zip is
installed. It opens the COHO dock through the plugin's own action, picks the demo roads and buildings,
presses Run, waits for the background task, and saves the whole window (``docs/img/qgis_window.png``) and a
3D map view of the result extruded by height (``docs/img/map_3d.png``, QGIS's default camera: from above;
3.22's Python API does not reach the 3D camera). With ``COHO_SHOT_TOOL=regenerate`` it redesigns instead:
the blocks layer of *Build city graph*, twenty blocks around the city's centre selected on the map, the dock's
*Regenerate area* in two variants, the first shown (``docs/img/redesign_window.png``, ``docs/img/redesign_3d.png``).
Then QGIS quits; the exit status says whether every step held (``COHO_SHOT_STATUS`` file).
"""

import os

from qgis.core import QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsProject, QgsVectorLayer
from qgis.PyQt.QtCore import QTimer
from qgis.PyQt.QtWidgets import QAction, QApplication, QToolButton, QWidget
from qgis.utils import iface, plugins

DEMO = os.environ["COHO_DEMO_PBF"]
OUT = os.environ["COHO_SHOT_DIR"]
STATUS = os.environ["COHO_SHOT_STATUS"]
REDESIGN = os.environ.get("COHO_SHOT_TOOL") == "regenerate"
#: the result layer to show, and the two pictures' names
RESULT, WINDOW_PNG, THREE_D_PNG = (("variant 1", "redesign_window.png", "redesign_3d.png") if REDESIGN else
                                   ("completed layout", "qgis_window.png", "map_3d.png"))
SELECTED_BLOCKS = 20
state = {"waited": 0}


def report(message: str) -> None:
    with open(STATUS, "a", encoding="utf-8") as handle:
        handle.write(message + "\n")


def grab(widget: QWidget, name: str) -> None:
    """The widget as it is on the (virtual) screen, OpenGL content included."""
    QApplication.processEvents()
    origin = widget.mapToGlobal(widget.rect().topLeft())
    image = QApplication.primaryScreen().grabWindow(0, origin.x(), origin.y(), widget.width(), widget.height())
    path = os.path.join(OUT, name)
    image.save(path)
    report(f"saved {path}")


def start() -> None:
    plugin = plugins.get("coho_qgis")
    if plugin is None:
        report("error: the coho_qgis plugin is not loaded")
        return finish()
    iface.mainWindow().showMaximized()
    roads = QgsVectorLayer(f"{DEMO}|layername=lines", "roads", "ogr")
    buildings = QgsVectorLayer(f"{DEMO}|layername=multipolygons", "osm polygons", "ogr")
    QgsProject.instance().addMapLayers([buildings, roads])
    iface.layerTreeView().layerTreeModel().rootGroup().findLayer(buildings.id()).setItemVisibilityChecked(False)
    plugin.action.setChecked(True)                     # the menu / toolbar action opens the dock
    dock = plugin.dock
    dock.tool.setCurrentIndex(dock.tool.findData("coho:completelayout"))
    dock.roads.setLayer(roads)
    dock.buildings.setLayer(buildings)
    if REDESIGN:
        select_area(dock, roads, buildings)
    if dock.run() is None:
        report("error: the dock did not start a task")
        return finish()
    report("task started")
    QTimer.singleShot(500, lambda: wait(dock))


def select_area(dock, roads, buildings) -> None:
    """The blocks layer of Build city graph, its occupied blocks nearest the centre selected, as the dock's
    area of a two-variant Regenerate area."""
    from qgis import processing
    result = processing.run("coho:buildcitygraph", {"ROADS": roads, "BUILDINGS": buildings,
                                                    "OUTPUT_BLOCKS": "TEMPORARY_OUTPUT"})
    blocks = result["OUTPUT_BLOCKS"]
    blocks.setName("blocks")
    QgsProject.instance().addMapLayer(blocks)
    centre = blocks.extent().center()
    occupied = [f for f in blocks.getFeatures() if f["n_buildings"] and f["n_buildings"] > 0]
    occupied.sort(key=lambda f: f.geometry().centroid().asPoint().distance(centre))
    blocks.selectByIds([f.id() for f in occupied[:SELECTED_BLOCKS]])
    dock.tool.setCurrentIndex(dock.tool.findData("coho:regeneratearea"))
    dock.area.setLayer(blocks)
    dock.area_selected.setChecked(True)
    dock.variants.setValue(2)
    report(f"selected {len(occupied[:SELECTED_BLOCKS])} blocks to regenerate")


def outline_area(blocks) -> None:
    """The blocks drawn as outlines, the regenerated (selected) ones in thick red; the selection cleared, so
    that its yellow fill does not hide the buildings."""
    from qgis.core import QgsFillSymbol, QgsRuleBasedRenderer
    chosen = ",".join(str(i) for i in blocks.selectedFeatureIds())
    root = QgsRuleBasedRenderer.Rule(None)
    for expression, colour, width in ((f"$id IN ({chosen})", "220,30,30", "0.9"), ("ELSE", "120,120,120", "0.2")):
        symbol = QgsFillSymbol.createSimple({"style": "no", "outline_color": colour, "outline_width": width})
        root.appendChild(QgsRuleBasedRenderer.Rule(symbol, filterExp=expression))
    blocks.setRenderer(QgsRuleBasedRenderer(root))
    blocks.removeSelection()
    blocks.triggerRepaint()


def wait(dock) -> None:
    state["waited"] += 1
    if dock.task is not None and state["waited"] < 600:
        return QTimer.singleShot(500, lambda: wait(dock))
    layouts = QgsProject.instance().mapLayersByName(RESULT)
    if not layouts:
        report("error: no result layer after the task: " + dock.log.toPlainText().replace("\n", " | "))
        return finish()
    layout = layouts[0]
    report(f"result layer with {layout.featureCount()} buildings")
    tree = iface.layerTreeView().layerTreeModel().rootGroup()
    for other in QgsProject.instance().mapLayersByName("variant 2"):
        tree.findLayer(other.id()).setItemVisibilityChecked(False)
    if REDESIGN:
        outline_area(QgsProject.instance().mapLayersByName("blocks")[0])
        for roads in QgsProject.instance().mapLayersByName("roads"):     # the blocks' outlines show the streets
            tree.findLayer(roads.id()).setItemVisibilityChecked(False)
    extent = layout.extent()
    extent.scale(0.4 if REDESIGN else 0.8)
    # the 3D view needs a projected map CRS; the layers stay in theirs (EPSG:4326)
    QgsProject.instance().setCrs(QgsCoordinateReferenceSystem("EPSG:3067"))
    extent = QgsCoordinateTransform(layout.crs(), QgsProject.instance().crs(), QgsProject.instance()).transform(extent)
    iface.mapCanvas().setExtent(extent)
    iface.mapCanvas().refresh()
    QTimer.singleShot(4000, lambda: window_shot())


def window_shot() -> None:
    grab(iface.mainWindow(), WINDOW_PNG)
    action = iface.mainWindow().findChild(QAction, "mActionNew3DMapCanvas")
    if action is None:
        report("error: this QGIS has no 3D map view")
        return finish()
    QTimer.singleShot(3000, accept_question)       # QGIS may ask for the new view's title
    action.trigger()
    QTimer.singleShot(12000, three_d_shot)


def accept_question() -> None:
    dialog = QApplication.activeModalWidget()
    if dialog is not None:
        text = dialog.text() if hasattr(dialog, "text") else ""
        report(f"accepted the dialog {dialog.windowTitle()!r}: {text!r}")
        dialog.accept()


def three_d_shot() -> None:
    views = [w for w in QApplication.topLevelWidgets() + iface.mainWindow().findChildren(QWidget)
             if "3DMapCanvas" in w.metaObject().className() and w.isVisible()]
    if not views:
        names = sorted({w.metaObject().className() for w in QApplication.allWidgets()
                        if "3D" in w.metaObject().className() or "Map" in w.metaObject().className()})
        report(f"error: no 3D map view opened (3D widgets: {names})")
        return finish()
    report("3D views: " + ", ".join(w.metaObject().className() for w in views))
    docks = [w for w in views if w.metaObject().className() == "Qgs3DMapCanvasDockWidget"]
    view = docks[0] if docks else views[0]
    if hasattr(view, "setFloating"):
        view.setFloating(True)
    view.resize(1200, 800)
    view.move(100, 100)
    buttons = {b.toolTip(): b for b in view.findChildren(QToolButton)}
    for _ in range(2):
        buttons["Zoom In"].click()
    QTimer.singleShot(8000, lambda: (grab(view, THREE_D_PNG), finish()))


def finish() -> None:
    report("done")
    QgsProject.instance().setDirty(False)              # no "save the project?" question on exit
    QTimer.singleShot(500, iface.actionExit().trigger)
    QTimer.singleShot(5000, lambda: os._exit(0))        # if QGIS still waits for something, leave anyway


def guarded(step):
    """A timer callback that reports an exception and ends the run instead of leaving QGIS waiting."""
    def run(*args):
        try:
            step(*args)
        except Exception as err:  # noqa: BLE001  (any failure must end the run)
            report(f"error: {step.__name__}: {type(err).__name__}: {err}")
            finish()
    return run


start, wait, window_shot, three_d_shot = guarded(start), guarded(wait), guarded(window_shot), guarded(three_d_shot)
QTimer.singleShot(2000, start)
