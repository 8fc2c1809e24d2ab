"""The default look of COHO's building layers: colour by height in 2D, extrusion by height in 3D.

``style_buildings`` applies it to a layer with a ``height`` field (metres); ``resources/styles/`` holds the
same styles as QML files (``make styles``) for layers made elsewhere: ``buildings_height.qml`` (graduated
colours and the 3D extrusion) and ``buildings_25d.qml`` (QGIS's 2.5D renderer, for a 3D look in the 2D map).
"""

from __future__ import annotations

import os
from typing import Dict, Optional

from qgis.core import (QgsClassificationQuantile, QgsFillSymbol, QgsGradientColorRamp, QgsGraduatedSymbolRenderer,
                       QgsProperty, QgsRendererRange, QgsVectorLayer)
from qgis.PyQt.QtGui import QColor

HEIGHT_FIELD = "height"
#: the QML files of ``resources/styles`` (``make styles`` writes them from this module)
STYLES_DIR = os.path.join(os.path.dirname(__file__), "resources", "styles")
HEIGHT_QML = os.path.join(STYLES_DIR, "buildings_height.qml")
#: destinations that are no file of their own (a memory layer; a table in a database file)
NOT_OWN_FILES = ("", "TEMPORARY_OUTPUT", "memory:")
#: height class limits in metres: garages, houses, low-rise, mid-rise, high-rise
HEIGHT_BREAKS = (0.0, 4.0, 8.0, 12.0, 20.0, 40.0, 1000.0)
LOW, HIGH = QColor("#fde9b5"), QColor("#8c1d40")


UNKNOWN = -1.0   # where the height is NULL the class expression gives this, drawn grey


def graduated_by_height(field: str = HEIGHT_FIELD) -> QgsGraduatedSymbolRenderer:
    """Height classes (``HEIGHT_BREAKS``) coloured light to dark, plus grey for an unknown height."""
    ramp = QgsGradientColorRamp(LOW, HIGH)
    unknown = QgsFillSymbol.createSimple({"color": "#bdbdbd", "outline_color": "#5a5a5a", "outline_width": "0.1"})
    ranges = [QgsRendererRange(UNKNOWN - 0.5, UNKNOWN + 0.5, unknown, "height unknown")]
    steps = len(HEIGHT_BREAKS) - 1
    for k, (lo, hi) in enumerate(zip(HEIGHT_BREAKS, HEIGHT_BREAKS[1:])):
        symbol = QgsFillSymbol.createSimple({"color": ramp.color(k / max(steps - 1, 1)).name(),
                                             "outline_color": "#5a5a5a", "outline_width": "0.1"})
        label = f"{lo:g} - {hi:g} m" if hi < 1000 else f"over {lo:g} m"
        ranges.append(QgsRendererRange(lo, hi, symbol, label))
    renderer = QgsGraduatedSymbolRenderer(f'coalesce("{field}", {UNKNOWN:g})', ranges)
    renderer.setSourceColorRamp(ramp)
    renderer.setClassificationMethod(QgsClassificationQuantile())
    return renderer


def extrusion_3d(field: str = HEIGHT_FIELD):
    """A 3D renderer extruding each footprint by its height (None where the 3D library is missing)."""
    try:
        from qgis._3d import QgsPhongMaterialSettings, QgsPolygon3DSymbol, QgsVectorLayer3DRenderer
    except ImportError:
        return None
    symbol = QgsPolygon3DSymbol()
    properties = symbol.dataDefinedProperties()
    properties.setProperty(QgsPolygon3DSymbol.PropertyExtrusionHeight, QgsProperty.fromExpression(
        f'coalesce("{field}", 6)'))
    symbol.setDataDefinedProperties(properties)
    material = QgsPhongMaterialSettings()
    material.setDiffuse(QColor("#d9c8a9"))
    material.setAmbient(QColor("#6b5e4a"))
    symbol.setMaterial(material)
    return QgsVectorLayer3DRenderer(symbol)


def style_buildings(layer: QgsVectorLayer) -> None:
    """Colour by height, extrude by height in the 3D view; a layer without a height field is left alone."""
    if layer.fields().indexOf(HEIGHT_FIELD) < 0:
        return
    layer.setRenderer(graduated_by_height())
    renderer_3d = extrusion_3d()
    if renderer_3d is not None:
        layer.setRenderer3D(renderer_3d)
    layer.triggerRepaint()


def two_and_a_half_d(layer: QgsVectorLayer, angle: float = 70.0) -> None:
    """QGIS's 2.5D renderer: footprints drawn as blocks of their height in the 2D map.

    The renderer reads the height and the view angle from the layer variables ``qgis_25d_height`` and
    ``qgis_25d_angle`` (expressions), as its own settings widget writes them.
    """
    from qgis.core import Qgs25DRenderer, QgsExpressionContextUtils
    # the renderer offsets roofs in layer units: metres, or degrees for a geographic layer (1 deg ~ 111 km)
    per_metre = " / 111320.0" if layer.crs().isGeographic() else ""
    QgsExpressionContextUtils.setLayerVariable(layer, "qgis_25d_height", f'coalesce("{HEIGHT_FIELD}", 6){per_metre}')
    QgsExpressionContextUtils.setLayerVariable(layer, "qgis_25d_angle", str(angle))
    renderer = Qgs25DRenderer()
    renderer.setShadowEnabled(True)
    layer.setRenderer(renderer)
    layer.triggerRepaint()


def probability_style(layer: QgsVectorLayer, field: str = "p_disadvantaged") -> None:
    """Blocks graduated from blue (0) to red (1) by a probability field; NULL drawn grey."""
    if layer.fields().indexOf(field) < 0:
        return
    ramp = QgsGradientColorRamp(QColor("#2c7bb6"), QColor("#d7191c"))
    ranges = [QgsRendererRange(-1.5, -0.5, QgsFillSymbol.createSimple({"color": "#d9d9d9", "outline_width": "0.1"}),
                               "not scored")]
    for k in range(5):
        lo, hi = k / 5, (k + 1) / 5
        symbol = QgsFillSymbol.createSimple({"color": ramp.color(k / 4).name(), "outline_color": "#ffffff",
                                             "outline_width": "0.1"})
        ranges.append(QgsRendererRange(lo, hi + (1e-9 if k == 4 else 0.0), symbol, f"{lo:.1f} - {hi:.1f}"))
    layer.setRenderer(QgsGraduatedSymbolRenderer(f'coalesce("{field}", -1)', ranges))
    layer.triggerRepaint()


class LayerStyler:
    """A Processing layer post-processor applying ``style`` (a function of the layer) when QGIS loads it.

    Create it on the main thread (``postProcessAlgorithm``) and keep a reference while the layer loads.
    """

    def __init__(self, style) -> None:
        from qgis.core import QgsProcessingLayerPostProcessorInterface

        class _Styler(QgsProcessingLayerPostProcessorInterface):
            def postProcessLayer(self, layer, context, feedback):  # noqa: N802
                if isinstance(layer, QgsVectorLayer):
                    style(layer)

        self.post_processor = _Styler()


def attach_style(algorithm, context, dest, style) -> None:
    """From an algorithm's ``postProcessAlgorithm`` (main thread): apply ``style`` to ``dest`` when it loads."""
    if dest and context.willLoadLayerOnCompletion(dest):
        algorithm._styler = LayerStyler(style)     # kept on the algorithm while the layer loads
        context.layerToLoadOnCompletionDetails(dest).setPostProcessor(algorithm._styler.post_processor)


def attach_building_style(algorithm, context, dest) -> None:
    attach_style(algorithm, context, dest, style_buildings)


def style_file_for(dest: Optional[str]) -> Optional[str]:
    """The ``.qml`` path QGIS reads as the default style of a written file destination (``out.shp`` ->
    ``out.qml``), or None where the destination is no file of its own: a memory layer, or a table of a file
    that may hold others (``path|layername=...``: one .qml beside it would style every layer of the file)."""
    if dest is None or dest.strip() in NOT_OWN_FILES or dest.startswith(("memory:", "ogr:", "spatialite:",
                                                                         "postgres", "TEMPORARY")):
        return None
    if "|" in dest:
        return None
    if not os.path.isfile(dest):
        return None
    return os.path.splitext(dest)[0] + ".qml"


def with_aliases(qml_text: str, aliases: Dict[str, str]) -> str:
    """The style text with ``aliases`` ({field: alias}) added to its ``<aliases>``: the names QGIS shows for
    fields a Shapefile had to rename."""
    from html import escape                     # quotes too: a safe XML attribute value
    lines = "".join(f'    <alias index="0" name="{escape(alias)}" field="{escape(field)}"/>\n'
                    for field, alias in aliases.items())
    if "<aliases>\n" not in qml_text:
        return qml_text
    return qml_text.replace("<aliases>\n", "<aliases>\n" + lines, 1)


def write_style_beside(dest: Optional[str], qml: str = HEIGHT_QML,
                       aliases: Optional[Dict[str, str]] = None) -> Optional[str]:
    """Store the building style (``qml``) with a written file destination, so that it opens styled by height
    in QGIS: a ``.qml`` beside a file of its own (``style_file_for``; a Shapefile, a GeoPackage of one
    layer), or, for a table of a GeoPackage (``path|layername=name``), the table's default style in the
    GeoPackage's ``layer_styles``. Returns where it went, or None where ``dest`` is no file (a memory layer)
    or the style could not be stored. The .qml is written completely or not at all; ``aliases`` ({field:
    the name it stands for}) go into it (``with_aliases``)."""
    if dest is None:
        return None
    path = dest.split("|", 1)[0]
    if "|layername=" in dest and os.path.isfile(path) and path.lower().endswith(".gpkg"):
        layer = QgsVectorLayer(dest, "styled", "ogr")
        if not layer.isValid():
            return None
        _, loaded = layer.loadNamedStyle(qml)
        if not loaded or layer.saveStyleToDatabase("COHO height", "COHO: buildings by height", True, ""):
            return None                       # (saveStyleToDatabase returns its error message)
        return f"{path} (the default style of layer {dest.split('layername=', 1)[1].split('|')[0]})"
    target = style_file_for(dest)
    if target is None:
        return None
    from .engine.common.files import write_text
    with open(qml, encoding="utf-8") as handle:
        write_text(target, with_aliases(handle.read(), aliases or {}))
    return target
