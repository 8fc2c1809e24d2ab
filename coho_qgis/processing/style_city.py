"""The style city of *Generate layout* and *Generate with style*: a file, or the style city's own layers.

A style city can be given as

* a COHO city graph GeoPackage: *Build city graph*'s "City graph file" output, or ``python3 -m engine
  prepare``'s;
* a GeoPackage holding *Build city graph*'s "Blocks" and "Buildings with blocks" layers (both saved into one
  file), whose blocks are taken as they are and whose buildings are assigned to them again;
* its roads and buildings layers (STYLE_ROADS, STYLE_BUILDINGS), made blocks with the tool's own block
  options.

Its occupied blocks' codes become ``engine.generation.style.StyleSource``'s super nodes.
"""

from __future__ import annotations

from typing import Optional, Tuple

from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterFile, QgsVectorLayer)

from . import city_inputs

STYLE_CITY, STYLE_ROADS, STYLE_BUILDINGS = "STYLE_CITY", "STYLE_ROADS", "STYLE_BUILDINGS"
FILE_LABEL = ("Style city file (.gpkg: Build city graph's 'City graph file' output, a GeoPackage holding its "
              "Blocks and Buildings with blocks layers, or 'python3 -m engine prepare')")


def add_style_parameters(algorithm) -> None:
    """The style city as a file or as two layers; all optional (``style_problem`` says what is missing)."""
    algorithm.addParameter(QgsProcessingParameterFile(STYLE_CITY, FILE_LABEL, extension="gpkg", optional=True))
    algorithm.addParameter(QgsProcessingParameterFeatureSource(
        STYLE_ROADS, "Style city roads (instead of a file; OSM: the 'lines' layer)", [QgsProcessing.TypeVectorLine],
        optional=True))
    algorithm.addParameter(QgsProcessingParameterFeatureSource(
        STYLE_BUILDINGS, "Style city buildings (with its roads; OSM: the 'multipolygons' layer)",
        [QgsProcessing.TypeVectorPolygon], optional=True))


def _given(algorithm, parameters, key: str, context) -> bool:
    value = parameters.get(key)
    if value is None or value == "":
        return False
    if key == STYLE_CITY:
        return bool(algorithm.parameterAsFile(parameters, key, context))
    return True


def style_problem(algorithm, parameters, context, required: bool) -> Optional[str]:
    """Why the style city parameters do not name one style city (None: they do, or none is given and
    ``required`` is False)."""
    has_file = _given(algorithm, parameters, STYLE_CITY, context)
    roads, buildings = (_given(algorithm, parameters, k, context) for k in (STYLE_ROADS, STYLE_BUILDINGS))
    if has_file and (roads or buildings):
        return "Give the style city either as a file (STYLE_CITY) or as layers (STYLE_ROADS, STYLE_BUILDINGS), not both"
    if roads != buildings:
        return "A style city from layers needs both its roads (STYLE_ROADS) and its buildings (STYLE_BUILDINGS)"
    if required and not (has_file or roads):
        return ("Give a style city: a file (STYLE_CITY: Build city graph's 'City graph file' output) or its "
                "roads and buildings layers (STYLE_ROADS, STYLE_BUILDINGS)")
    return None


def wanted(algorithm, parameters, context) -> bool:
    return _given(algorithm, parameters, STYLE_CITY, context) or _given(algorithm, parameters, STYLE_ROADS, context)


def _field_names(layer) -> set:
    definition = layer.GetLayerDefn()
    return {definition.GetFieldDefn(k).GetName().lower() for k in range(definition.GetFieldCount())}


def graph_layers(path: str) -> Optional[Tuple[Optional[str], Optional[str]]]:
    """(blocks layer, buildings layer) of a GeoPackage holding *Build city graph*'s outputs (either may be
    None: not in the file), or None where the file is (or may be) a COHO city graph file or holds neither."""
    from osgeo import ogr
    from ..engine.graph.graph_file import BLOCK_FIELDS, BUILDING_FIELDS
    try:
        dataset = ogr.Open(path, 0)
    except RuntimeError:
        return None
    if dataset is None:
        return None
    names = [dataset.GetLayer(k).GetName() for k in range(dataset.GetLayerCount())]
    if "metadata" in names:                  # a city graph file: read_city_graph reads (or refuses) it
        return None
    block_names, building_names = {n for n, _ in BLOCK_FIELDS}, {n for n, _ in BUILDING_FIELDS}
    blocks = buildings = None
    for name in names:
        fields = _field_names(dataset.GetLayerByName(name))
        if blocks is None and block_names <= fields:
            blocks = name
        elif buildings is None and building_names <= fields:
            buildings = name
    dataset = None
    return None if blocks is None and buildings is None else (blocks, buildings)


def style_graph(algorithm, parameters, context, feedback, progress_end: float):
    """The style city's city graph (``progress_end``: where the bar stands when it is made)."""
    from ..engine.graph.graph_file import read_city_graph
    from ..engine.common.errors import InputError
    path = algorithm.parameterAsFile(parameters, STYLE_CITY, context)
    if not path:
        roads = city_inputs.unchecked_source(algorithm, parameters, STYLE_ROADS, context)
        buildings = city_inputs.unchecked_source(algorithm, parameters, STYLE_BUILDINGS, context)
        classes = [c.strip() for c in algorithm.parameterAsString(parameters, city_inputs.ROAD_CLASSES, context)
                   .split(",") if c.strip()]
        feedback.pushInfo("Style city from its roads and buildings layers:")
        return city_inputs.graph_of_sources(
            roads, buildings, None, city_inputs.prepare_options(algorithm, parameters, context), feedback,
            algorithm.parameterAsString(parameters, city_inputs.ROAD_FIELD, context), classes, 0.0, progress_end,
            "style")[0]
    layers = graph_layers(path)
    if layers is None:
        try:
            return read_city_graph(path)
        except InputError as err:
            raise QgsProcessingException(f"Style city: {err}") from err
    blocks_name, buildings_name = layers
    if blocks_name is None or buildings_name is None:
        have, lack = ("Blocks", "Buildings with blocks") if buildings_name is None else \
            ("Buildings with blocks", "Blocks")
        raise QgsProcessingException(
            f"Style city {path}: it holds Build city graph's '{have}' layer but not its '{lack}': save both into "
            "one GeoPackage, or write Build city graph's 'City graph file' output, or give the style city's roads "
            "and buildings layers")
    blocks = QgsVectorLayer(f"{path}|layername={blocks_name}", "style blocks", "ogr")
    buildings = QgsVectorLayer(f"{path}|layername={buildings_name}", "style buildings", "ogr")
    if not blocks.isValid() or not buildings.isValid():
        raise QgsProcessingException(f"Style city {path}: its layers cannot be read")
    feedback.pushInfo(f"Style city from Build city graph's layers '{blocks_name}' and '{buildings_name}' of {path}:")
    return city_inputs.graph_of_sources(None, buildings, blocks, city_inputs.prepare_options(algorithm, parameters,
                                                                                              context),
                                        feedback, progress_end=progress_end, name="style")[0]


def style_source(algorithm, parameters, context, feedback, bvae, seed: int, progress_end: float):
    """The ``engine.generation.style.StyleSource`` of the style city: its occupied blocks' codes; the bar goes from 0 to
    ``progress_end`` (made graph at two thirds, then its codes)."""
    from ..engine.common.errors import InputError
    from ..engine.common.progress import Cancelled
    from ..engine.generation.style import StyleSource
    from ..engine.models.gmae_model import city_codes
    other = style_graph(algorithm, parameters, context, feedback, progress_end * 2 / 3)
    if feedback.isCanceled():
        raise city_inputs.cancelled()
    feedback.setProgressText("codes of the style city")
    try:
        codes = city_codes(other, bvae, seed, progress=city_inputs.engine_progress(feedback, progress_end * 2 / 3,
                                                                                  progress_end))
        return StyleSource.from_codes(codes, occupied=other.n_buildings_per_block > 0)
    except Cancelled:
        raise city_inputs.cancelled() from None
    except InputError as err:
        raise QgsProcessingException(f"Style city: {err}") from err
