"""The inputs every COHO tool starts from: roads (+ buildings, or blocks) and how to make blocks of them.

``add_city_parameters`` declares them on an algorithm; ``city_graph`` reads them (in the engine's local
metric CRS) and builds the engine's city graph, returning it with the working and the output CRS.
"""

from __future__ import annotations

import time
from typing import Tuple

from qgis.core import (QgsFeatureRequest, QgsProcessing, QgsProcessingException, QgsProcessingParameterDefinition,
                       QgsProcessingParameterEnum,
                       QgsProcessingParameterFeatureSource, QgsProcessingParameterField,
                       QgsProcessingParameterNumber, QgsProcessingParameterString)

ROADS, BUILDINGS, BLOCKS = "ROADS", "BUILDINGS", "BLOCKS"
ROAD_FIELD, ROAD_CLASSES, MIN_AREA, MAX_AREA, EMPTY_BLOCKS = ("ROAD_FIELD", "ROAD_CLASSES", "MIN_AREA", "MAX_AREA",
                                                              "EMPTY_BLOCKS")
SNAP = "SNAP"
#: how each of ``engine.graph.assign.KNOWN_POLICIES`` reads in the tools (a policy missing here shows its own word)
POLICY_LABELS = {"auto": "decided from land use and neighbours", "known": "known to be empty",
                 "unknown": "unmapped (unknown)"}
#: what the tools say about OSM files (the dock and the help texts)
OSM_LAYERS = ("From an OSM file (.osm.pbf): its 'lines' layer is the roads, its 'multipolygons' layer the "
              "buildings (other polygons there, parks and water, are read as land use).")


def empty_policies() -> tuple:
    """``engine.graph.assign.KNOWN_POLICIES``, in the order of the EMPTY_BLOCKS choices."""
    from ..engine.graph.assign import KNOWN_POLICIES
    return tuple(KNOWN_POLICIES)


def add_city_parameters(algorithm, blocks: bool = True, buildings_label: str = "Buildings") -> None:
    from ..engine.graph.blocks import MAX_SNAP_M, BlockOptions
    from ..engine.reading.osm_tags import DEFAULT_ROAD_CLASSES
    defaults = BlockOptions()
    algorithm.addParameter(QgsProcessingParameterFeatureSource(
        ROADS, "Roads (centrelines; OSM: the 'lines' layer)", [QgsProcessing.TypeVectorLine], optional=blocks))
    algorithm.addParameter(QgsProcessingParameterFeatureSource(
        BUILDINGS, f"{buildings_label} (OSM: the 'multipolygons' layer)", [QgsProcessing.TypeVectorPolygon],
        optional=True))
    if blocks:
        algorithm.addParameter(QgsProcessingParameterFeatureSource(
            BLOCKS, "Blocks (instead of roads, e.g. census blocks)", [QgsProcessing.TypeVectorPolygon],
            optional=True))
    algorithm.addParameter(QgsProcessingParameterField(ROAD_FIELD, "Road class field", "highway", ROADS,
                                                       optional=True))
    algorithm.addParameter(QgsProcessingParameterString(
        ROAD_CLASSES, "Road classes that bound blocks (comma-separated)", ",".join(DEFAULT_ROAD_CLASSES)))
    algorithm.addParameter(QgsProcessingParameterNumber(
        MIN_AREA, "Smallest block (m2)", QgsProcessingParameterNumber.Double, defaults.min_area_m2, minValue=0.0))
    algorithm.addParameter(QgsProcessingParameterNumber(
        MAX_AREA, "Largest block (m2; larger faces are no block, their buildings are kept unassigned)",
        QgsProcessingParameterNumber.Double, defaults.max_area_m2, minValue=0.0))
    algorithm.addParameter(QgsProcessingParameterEnum(
        EMPTY_BLOCKS, "Empty blocks are", [POLICY_LABELS.get(p, p) for p in empty_policies()], defaultValue=0))
    snap = QgsProcessingParameterNumber(
        SNAP, "Join a road end to a road closer than (m; about 1 for roads cut from vector tiles)",
        QgsProcessingParameterNumber.Double, defaults.snap_m, minValue=0.0, maxValue=MAX_SNAP_M)
    snap.setFlags(snap.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
    algorithm.addParameter(snap)


#: what a cancelled run says (a QgsProcessingException: Processing, qgis_process and the dock report a
#: failure, never a result)
CANCELLED = "Cancelled: nothing was written"
#: seconds between two looks at qgis_process's events (its Ctrl-C reaches the feedback only through them)
EVENT_INTERVAL = 0.2


def cancelled():
    """The exception a cancelled COHO run ends with."""
    return QgsProcessingException(CANCELLED)


def _delivers_signals_here() -> bool:
    """Whether this is qgis_process's main thread, where Ctrl-C (SIGINT) becomes ``feedback.cancel()`` only
    when Qt's events are processed (``UnixSignalWatcher``): qgis_process looks at them only on a progress
    change, at most every 2 s, and with --json never; the engine's callback looks every EVENT_INTERVAL."""
    from qgis.core import QgsApplication
    from qgis.PyQt.QtCore import QThread
    app = QgsApplication.instance()
    return app is not None and app.platform() == "qgis_process" and QThread.currentThread() == app.thread()


def engine_progress(feedback, start: float = 0.0, end: float = 100.0):
    """An engine progress callback that drives ``feedback`` and stops the engine (``Cancelled``) when it is
    cancelled. The engine may call it often: the bar moves by whole tenths of a percent, a step's text is
    sent when it changes."""
    from qgis.PyQt.QtCore import QCoreApplication
    from ..engine.common.progress import Cancelled
    shown = {"value": None, "text": None, "events": time.monotonic()}
    events = _delivers_signals_here()

    def progress(fraction: float, message: str) -> None:
        if events and time.monotonic() - shown["events"] >= EVENT_INTERVAL:
            QCoreApplication.processEvents()
            shown["events"] = time.monotonic()
        if feedback.isCanceled():
            raise Cancelled()
        value = round(start + (end - start) * min(max(fraction, 0.0), 1.0), 1)
        if value != shown["value"]:
            feedback.setProgress(value)
            shown["value"] = value
        if message != shown["text"]:
            feedback.setProgressText(message)
            shown["text"] = message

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


def block_options(algorithm, parameters, context):
    """The engine's ``BlockOptions`` of the MIN_AREA, MAX_AREA and SNAP parameters (its defaults where absent)."""
    from dataclasses import replace
    from ..engine.graph.blocks import BlockOptions
    options = BlockOptions()
    if algorithm.parameterDefinition(MIN_AREA) is not None:
        options = replace(options, min_area_m2=algorithm.parameterAsDouble(parameters, MIN_AREA, context))
    if algorithm.parameterDefinition(MAX_AREA) is not None:
        options = replace(options, max_area_m2=algorithm.parameterAsDouble(parameters, MAX_AREA, context))
    if algorithm.parameterDefinition(SNAP) is not None:
        options = replace(options, snap_m=algorithm.parameterAsDouble(parameters, SNAP, context))
    if options.max_area_m2 <= options.min_area_m2:
        raise QgsProcessingException(f"The largest block ({options.max_area_m2:g} m2) must be larger than the "
                                     f"smallest ({options.min_area_m2:g} m2)")
    return options


def city_graph(algorithm, parameters, context, feedback, progress_end: float = 100.0, progress_start: float = 0.0,
               roads_key: str = ROADS, buildings_key: str = BUILDINGS, blocks_key: str = BLOCKS,
               name: str = "city", feature_parts=None) -> Tuple:
    """(graph, working CRS, output CRS); cancelled: raises ``cancelled()``.

    The layers are the parameters ``roads_key``, ``buildings_key`` and ``blocks_key`` (a style city has its
    own); the block options are the algorithm's. ``feature_parts`` (a dict), if given, receives for every
    feature of the buildings layer read as a building its feature id -> the indices of its parts among the
    graph's buildings (``qgis_io.read_features``)."""
    roads, buildings, blocks = (unchecked_source(algorithm, parameters, key, context)
                                for key in (roads_key, buildings_key, blocks_key))
    classes = [c.strip() for c in algorithm.parameterAsString(parameters, ROAD_CLASSES, context).split(",")
               if c.strip()]
    return graph_of_sources(roads, buildings, blocks, prepare_options(algorithm, parameters, context), feedback,
                            algorithm.parameterAsString(parameters, ROAD_FIELD, context), classes, progress_start,
                            progress_end, name, feature_parts)


def prepare_options(algorithm, parameters, context):
    """The engine's ``PrepareOptions`` of the algorithm's block parameters."""
    from ..engine.graph.assign import KnownOptions
    from ..engine.graph.citygraph import PrepareOptions
    policy = empty_policies()[algorithm.parameterAsEnum(parameters, EMPTY_BLOCKS, context)] \
        if algorithm.parameterDefinition(EMPTY_BLOCKS) is not None else "auto"
    return PrepareOptions(blocks=block_options(algorithm, parameters, context), known=KnownOptions(policy=policy))


def graph_of_sources(roads, buildings, blocks, options, feedback, road_field: str = "", classes=(),
                     progress_start: float = 0.0, progress_end: float = 100.0, name: str = "city",
                     feature_parts=None) -> Tuple:
    """``city_graph`` of feature sources (or vector layers): roads or blocks, buildings (None: none)."""
    from .. import qgis_io
    from ..deps import MissingDependency, require
    try:
        require(["numpy", "shapely", "osgeo"])
    except MissingDependency as err:
        raise QgsProcessingException(str(err)) from err
    from ..engine.graph.citygraph import build_city_graph
    from ..engine.common.errors import InputError
    from ..engine.common.progress import Cancelled
    if roads is None and blocks is None:
        raise QgsProcessingException("Give a roads layer (or a blocks layer instead)")
    base, label = (blocks, "The blocks layer") if blocks is not None else (roads, "The roads layer")
    if buildings is not None:
        qgis_io.require_crs(buildings, "The buildings layer")
    working = qgis_io.working_crs(base, label)
    output_crs = base.sourceCrs()
    read_end = progress_start + 0.25 * (progress_end - progress_start)
    parts = {} if feature_parts is not None else None
    data = _read_sources(roads, buildings, blocks, working, output_crs, feedback, road_field, classes,
                         progress_start, read_end, parts)
    # the stray rule (engine.reading.strays.find_strays), as the command line applies it: features far from the
    # main data are left out, the working CRS chosen at the main data's centre (the layers read again there
    # where the strays had moved it)
    from ..engine.reading.strays import drop_strays, find_strays
    strays = find_strays(data)
    if strays.count and strays.centre_lonlat is not None:
        try:
            moved = qgis_io.working_crs(base, label, strays.centre_lonlat)
        except QgsProcessingException:
            moved = working                          # no working CRS there (near a pole): keep the first
        if moved != working:
            working = moved
            parts = {} if feature_parts is not None else None
            data = _read_sources(roads, buildings, blocks, working, output_crs, feedback, road_field, classes,
                                 progress_start, read_end, parts)
            strays = find_strays(data)
    if strays.count:
        kept_before = None
        if parts is not None and strays.masks["buildings"].any():
            import numpy as np
            kept_before = np.concatenate([[0], np.cumsum(~strays.masks["buildings"])])
        drop_strays(data, strays)
        if kept_before is not None:
            parts = {fid: range(int(kept_before[r.start]), int(kept_before[r.stop])) for fid, r in parts.items()}
        warn = getattr(feedback, "pushWarning", None) or feedback.reportError   # pushWarning: QGIS 3.20+
        warn(stray_warning(data, strays))
    if feature_parts is not None:
        feature_parts.update(parts)
    if blocks is None and not data.road_wkb:
        raise QgsProcessingException("The roads layer has no line left once the features far from the main "
                                     "data are left out")
    if feedback.isCanceled():
        raise cancelled()
    try:
        graph = build_city_graph(data, name, options, engine_progress(feedback, read_end, progress_end))
    except Cancelled:
        raise cancelled() from None
    except InputError as err:
        raise QgsProcessingException(str(err)) from err
    if feature_parts is not None and len(graph.buildings) != len(data.buildings):
        # the parts' indices are those of the buildings read: a graph that dropped or added some breaks them
        raise QgsProcessingException(f"COHO could not match the city graph's {len(graph.buildings)} buildings with "
                                     f"the {len(data.buildings)} read (a bug: report it)")
    feedback.pushInfo(", ".join(f"{k}: {v:.1f}" if isinstance(v, float) else f"{k}: {v}"
                                for k, v in graph.summary().items()))
    return graph, working, output_crs


def stray_warning(data, strays) -> str:
    """What the feedback says of the stray features left out (``engine.reading.strays.drop_strays``'s report)."""
    words = [(data.report.get(f"{word}_stray_dropped", 0), word) for word in ("roads", "buildings", "landuse",
                                                                              "blocks")]
    kinds = ", ".join(f"{n} {word}" for n, word in words if n)
    groups = strays.groups
    where = "; ".join(f"{g['features']} near {g['lon']:.4f}, {g['lat']:.4f} ({g['km']:.0f} km away)"
                      for g in groups[:3])
    more = f" and {len(groups) - 3} more groups" if len(groups) > 3 else ""
    centre = strays.centre_lonlat
    main = f" from the main data (centre {centre[0]:.4f}, {centre[1]:.4f})" if centre is not None else ""
    return (f"{strays.count} features far{main} were left out ({kinds}): {where}{more} (lon, lat, WGS 84). "
            "Remove them from the layers, or check their CRS, to silence this warning.")


def _read_sources(roads, buildings, blocks, working, output_crs, feedback, road_field, classes,
                  progress_start: float, read_end: float, feature_parts):
    """The layers read into a ``SourceData`` in the ``working`` CRS, each layer's features recorded
    (``SourceData.layer_ranges``, for the stray rule); cancelled: raises ``cancelled()``."""
    from .. import qgis_io
    from ..engine.reading.strays import POLYGON_KINDS
    from ..engine.reading.source_data import SourceData
    data = SourceData(source_crs=output_crs.authid() or output_crs.toWkt(), working_crs=working.toWkt())
    split = (progress_start + read_end) / 2 if buildings is not None else read_end

    def read(source, role, key, **kwargs):
        kinds = ("road_wkb",) if role == "roads" else POLYGON_KINDS
        before = {kind: len(getattr(data, kind)) for kind in kinds}
        qgis_io.read_features(data, source, role, qgis_io.transform(source.sourceCrs(), working), feedback,
                              **kwargs)
        for kind, first in before.items():
            end = len(getattr(data, kind))
            if end > first:
                data.layer_ranges.append((kind, key, source.sourceName(), first, end))

    if blocks is not None:
        read(blocks, "blocks", "blocks", progress=engine_progress(feedback, progress_start, split))
    else:
        read(roads, "roads", "roads", road_field=road_field, road_classes=classes,
             progress=engine_progress(feedback, progress_start, split))
        if feedback.isCanceled():
            raise cancelled()
        if not data.road_wkb:
            raise QgsProcessingException(
                f"The roads layer has no line of the classes {', '.join(classes)} in field {road_field!r}")
    if buildings is not None:
        read(buildings, "buildings", "buildings", progress=engine_progress(feedback, split, read_end),
             feature_parts=feature_parts)
    if feedback.isCanceled():
        raise cancelled()
    return data
