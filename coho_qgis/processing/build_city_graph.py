"""Processing algorithm *Build city graph*: roads (+ buildings, or blocks) to blocks, buildings and block edges."""

from __future__ import annotations

from qgis.core import QgsProcessing, QgsProcessingAlgorithm, QgsProcessingParameterFeatureSink, QgsWkbTypes

from . import city_inputs


class BuildCityGraph(QgsProcessingAlgorithm):
    OUTPUT_BLOCKS, OUTPUT_BUILDINGS, OUTPUT_EDGES = "OUTPUT_BLOCKS", "OUTPUT_BUILDINGS", "OUTPUT_EDGES"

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
            "roads' CRS. Input layers are never changed.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self)
        self.addParameter(QgsProcessingParameterFeatureSink(self.OUTPUT_BLOCKS, "Blocks", QgsProcessing.TypeVectorPolygon))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT_BUILDINGS, "Buildings with blocks", QgsProcessing.TypeVectorPolygon, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT_EDGES, "Block edges", QgsProcessing.TypeVectorLine, optional=True))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from .. import qgis_io
        from ..engine.citygraph import (BLOCK_FIELDS, BUILDING_FIELDS, EDGE_FIELDS, block_records, building_records,
                                        edge_records)
        made = city_inputs.city_graph(self, parameters, context, feedback)
        if made is None:
            return {}
        graph, working, output_crs = made
        back = qgis_io.transform(working, output_crs)
        results = {}
        for key, schema, kind, records in (
                (self.OUTPUT_BLOCKS, BLOCK_FIELDS, QgsWkbTypes.Polygon, block_records(graph)),
                (self.OUTPUT_BUILDINGS, BUILDING_FIELDS, QgsWkbTypes.Polygon, building_records(graph)),
                (self.OUTPUT_EDGES, EDGE_FIELDS, QgsWkbTypes.LineString, edge_records(graph))):
            fields = qgis_io.qgs_fields(schema)
            sink, dest = self.parameterAsSink(parameters, key, context, fields, kind, output_crs)
            if sink is None:
                continue
            qgis_io.write_records(sink, fields, records, back, feedback)
            results[key] = dest
        self._buildings_dest = results.get(self.OUTPUT_BUILDINGS)
        return results

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        """Runs on the main thread: style the buildings layer QGIS is about to load."""
        from ..styles import attach_building_style
        attach_building_style(self, context, getattr(self, "_buildings_dest", None))
        return {}
