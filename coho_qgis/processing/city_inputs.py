"""The inputs every COHO tool starts from: roads (+ buildings, or blocks) and how to make blocks of them.

``add_city_parameters`` declares them on an algorithm; ``city_graph`` reads them (in the engine's local
metric CRS) and builds the engine's city graph, returning it with the working and the output CRS.
"""

from __future__ import annotations

from typing import Optional, Tuple

from qgis.core import (QgsFeatureRequest, QgsProcessing, QgsProcessingException, QgsProcessingParameterEnum,
                       QgsProcessingParameterFeatureSource, QgsProcessingParameterField,
                       QgsProcessingParameterNumber, QgsProcessingParameterString)

ROADS, BUILDINGS, BLOCKS = "ROADS", "BUILDINGS", "BLOCKS"
ROAD_FIELD, ROAD_CLASSES, MIN_AREA, EMPTY_BLOCKS = "ROAD_FIELD", "ROAD_CLASSES", "MIN_AREA", "EMPTY_BLOCKS"
EMPTY_CHOICES = ("auto", "known", "unknown")


def add_city_parameters(algorithm, blocks: bool = True, buildings_label: str = "Buildings") -> None:
    from ..engine.sources import DEFAULT_ROAD_CLASSES
    algorithm.addParameter(QgsProcessingParameterFeatureSource(
        ROADS, "Roads (centrelines)", [QgsProcessing.TypeVectorLine], optional=blocks))
    algorithm.addParameter(QgsProcessingParameterFeatureSource(
        BUILDINGS, buildings_label, [QgsProcessing.TypeVectorPolygon], optional=True))
    if blocks:
        algorithm.addParameter(QgsProcessingParameterFeatureSource(
            BLOCKS, "Blocks (instead of roads, e.g. census blocks)", [QgsProcessing.TypeVectorPolygon],
            optional=True))
    algorithm.addParameter(QgsProcessingParameterField(ROAD_FIELD, "Road class field", "highway", ROADS,
                                                       optional=True))
    algorithm.addParameter(QgsProcessingParameterString(
        ROAD_CLASSES, "Road classes that bound blocks (comma-separated)", ",".join(DEFAULT_ROAD_CLASSES)))
    algorithm.addParameter(QgsProcessingParameterNumber(
        MIN_AREA, "Smallest block (m2)", QgsProcessingParameterNumber.Double, 500.0, minValue=0.0))
    algorithm.addParameter(QgsProcessingParameterEnum(
        EMPTY_BLOCKS, "Empty blocks are", ["decided from land use and neighbours", "known to be empty",
                                           "unmapped (unknown)"], defaultValue=0))


def engine_progress(feedback, start: float = 0.0, end: float = 100.0):
    """An engine progress callback that drives ``feedback`` and stops the engine when it is cancelled."""
    from ..engine.progress import Cancelled

    def progress(fraction: float, message: str) -> None:
        if feedback.isCanceled():
            raise Cancelled()
        feedback.setProgress(start + (end - start) * fraction)
        feedback.setProgressText(message)

    return progress


def unchecked_source(algorithm, parameters, name: str, context):
    """A feature source read without Processing's invalid-geometry stop: the engine repairs geometries
    itself (make_valid) and counts them, and OSM has many invalid ones."""
    if name not in parameters:
        return None
    check = context.invalidGeometryCheck()
    context.setInvalidGeometryCheck(QgsFeatureRequest.GeometryNoCheck)
    try:
        return algorithm.parameterAsSource(parameters, name, context)
    finally:
        context.setInvalidGeometryCheck(check)


def city_graph(algorithm, parameters, context, feedback, progress_end: float = 100.0) -> Optional[Tuple]:
    """(graph, working CRS, output CRS), or None when cancelled."""
    from .. import qgis_io
    from ..deps import MissingDependency, require
    try:
        require(["numpy", "shapely", "osgeo"])
    except MissingDependency as err:
        raise QgsProcessingException(str(err)) from err
    from ..engine.assign import KnownOptions
    from ..engine.blocks import BlockOptions
    from ..engine.citygraph import PrepareOptions, build_city_graph
    from ..engine.errors import InputError
    from ..engine.progress import Cancelled
    from ..engine.sources import SourceData
    roads, buildings, blocks = (unchecked_source(algorithm, parameters, name, context)
                                for name in (ROADS, BUILDINGS, BLOCKS))
    if roads is None and blocks is None:
        raise QgsProcessingException("Give a roads layer (or a blocks layer instead)")
    base, label = (blocks, "The blocks layer") if blocks is not None else (roads, "The roads layer")
    working = qgis_io.working_crs(base, label)
    output_crs = base.sourceCrs()
    data = SourceData(source_crs=output_crs.authid() or output_crs.toWkt(), working_crs=working.toWkt())
    classes = [c.strip() for c in algorithm.parameterAsString(parameters, ROAD_CLASSES, context).split(",")
               if c.strip()]
    road_field = algorithm.parameterAsString(parameters, ROAD_FIELD, context)
    if blocks is not None:
        qgis_io.read_features(data, blocks, "blocks", qgis_io.transform(blocks.sourceCrs(), working), feedback)
    else:
        qgis_io.read_features(data, roads, "roads", qgis_io.transform(roads.sourceCrs(), working), feedback,
                              road_field=road_field, road_classes=classes)
        if not data.road_wkb:
            raise QgsProcessingException(
                f"The roads layer has no line of the classes {', '.join(classes)} in field {road_field!r}")
    if buildings is not None:
        qgis_io.require_crs(buildings, "The buildings layer")
        qgis_io.read_features(data, buildings, "buildings", qgis_io.transform(buildings.sourceCrs(), working),
                              feedback)
    if feedback.isCanceled():
        return None
    empty = EMPTY_CHOICES[algorithm.parameterAsEnum(parameters, EMPTY_BLOCKS, context)]
    options = PrepareOptions(blocks=BlockOptions(min_area_m2=algorithm.parameterAsDouble(parameters, MIN_AREA,
                                                                                         context)),
                             known=KnownOptions(policy=empty))
    try:
        graph = build_city_graph(data, "city", options, engine_progress(feedback, 0.0, progress_end))
    except Cancelled:
        return None
    except InputError as err:
        raise QgsProcessingException(str(err)) from err
    feedback.pushInfo(", ".join(f"{k}: {v:.1f}" if isinstance(v, float) else f"{k}: {v}"
                                for k, v in graph.summary().items()))
    return graph, working, output_crs
