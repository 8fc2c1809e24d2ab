"""Processing algorithm *Build city graph*: roads (+ buildings, or blocks) to blocks, buildings and block edges."""

from __future__ import annotations

from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingParameterFeatureSink,
                       QgsProcessingParameterFileDestination, QgsWkbTypes)

from ..threads import GRAPH_MODULES
from . import city_inputs
from .base import CohoAlgorithm


class BuildCityGraph(CohoAlgorithm):
    OUTPUT_BLOCKS, OUTPUT_BUILDINGS, OUTPUT_EDGES = "OUTPUT_BLOCKS", "OUTPUT_BUILDINGS", "OUTPUT_EDGES"
    OUTPUT_GRAPH = "OUTPUT_GRAPH"
    NATIVE_MODULES = GRAPH_MODULES

    def name(self) -> str:
        return "buildcitygraph"

    def displayName(self) -> str:  # noqa: N802
        return "Build city graph"

    def group(self) -> str:
        return "City graph"

    def groupId(self) -> str:  # noqa: N802
        return "citygraph"

    def createInstance(self):  # noqa: N802
        return BuildCityGraph()

    def shortHelpString(self) -> str:  # noqa: N802
        return (
            "Polygonises the road centrelines into city blocks and builds COHO's city graph.\n\n"
            "Blocks: faces of the chosen road classes between the minimum area and 2 km2; thin empty faces "
            "(medians of dual carriageways) and water are dropped; the network is closed along the data extent "
            "(blocks there get at_edge = 1). Each building goes to the block holding its centroid. Per block: the "
            "paper's shape features s_aspect, s_area, s_convexity, s_centroid_dist, the building count, and whether "
            "its building data is known (an empty block among mapped ones, or in a park, is known to be empty; "
            "elsewhere it may just be unmapped). Edges join blocks facing each other across one road segment "
            "(or across a dropped median), with the centroid distance.\n\n"
            "Heights: height / building:height in metres, else building:levels x 3 m.\n"
            "Any input CRS works (geographic ones are reprojected to their UTM zone); outputs are written in the "
            "roads' CRS. Input layers are never changed.\n\n"
            f"{city_inputs.OSM_LAYERS}\n\n"
            "City graph file (optional): the whole graph in one GeoPackage, in the working (metric) CRS, as "
            "'python3 -m engine prepare' writes it: a style city for Generate layout and Generate with style, or "
            "the city of the command line's generate.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self)
        self.addParameter(QgsProcessingParameterFeatureSink(self.OUTPUT_BLOCKS, "Blocks", QgsProcessing.TypeVectorPolygon))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT_BUILDINGS, "Buildings with blocks", QgsProcessing.TypeVectorPolygon, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT_EDGES, "Block edges", QgsProcessing.TypeVectorLine, optional=True))
        self.addParameter(QgsProcessingParameterFileDestination(
            self.OUTPUT_GRAPH, "City graph file (a style city for Generate with style; the command line's city)",
            "GeoPackage (*.gpkg)", optional=True, createByDefault=False))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self.load_native_modules()           # before the engine's imports (``threads``)
        from .. import qgis_io
        from ..engine.graph.graph_file import (BLOCK_FIELDS, BUILDING_FIELDS, EDGE_FIELDS, block_records,
                                               building_records, edge_records)
        graph, working, output_crs = city_inputs.city_graph(self, parameters, context, feedback, progress_end=85.0)
        back = qgis_io.transform(working, output_crs)
        results = {}
        counts = (graph.n_blocks, len(graph.buildings), len(graph.edges))
        with qgis_io.Outputs(self, parameters, context) as outputs:
            for k, (key, schema, kind, records) in enumerate((
                    (self.OUTPUT_BLOCKS, BLOCK_FIELDS, QgsWkbTypes.Polygon, block_records(graph)),
                    (self.OUTPUT_BUILDINGS, BUILDING_FIELDS, QgsWkbTypes.Polygon, building_records(graph)),
                    (self.OUTPUT_EDGES, EDGE_FIELDS, QgsWkbTypes.LineString, edge_records(graph)))):
                dest = outputs.write(key, qgis_io.qgs_fields(schema), kind, output_crs, records, back, feedback,
                                     city_inputs.engine_progress(feedback, 85.0 + 5 * k, 90.0 + 5 * k), counts[k])
                if dest is not None:
                    results[key] = dest
            graph_file = self.parameterAsFileOutput(parameters, self.OUTPUT_GRAPH, context)
            if graph_file:
                from ..engine.graph.graph_file import write_city_graph
                from ..engine.common.errors import InputError
                if feedback.isCanceled():
                    raise city_inputs.cancelled()
                feedback.setProgressText("writing the city graph file")
                try:                         # complete or not at all
                    write_city_graph(graph, graph_file)
                except InputError as err:
                    raise QgsProcessingException(str(err)) from err
                results[self.OUTPUT_GRAPH] = graph_file
        from ..styles import write_style_beside
        write_style_beside(results.get(self.OUTPUT_BUILDINGS))
        self._buildings_dest = results.get(self.OUTPUT_BUILDINGS)
        return results

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        """Runs on the main thread: style the buildings layer QGIS is about to load."""
        from ..styles import attach_building_style
        attach_building_style(self, context, getattr(self, "_buildings_dest", None))
        return {}
