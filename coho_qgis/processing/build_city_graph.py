"""Processing algorithm *Build city graph*: roads (+ buildings, or blocks) to blocks, buildings and block edges."""

from __future__ import annotations

from qgis.core import (QgsFeatureRequest, QgsProcessing, QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingParameterEnum, QgsProcessingParameterFeatureSink,
                       QgsProcessingParameterFeatureSource, QgsProcessingParameterField,
                       QgsProcessingParameterNumber, QgsProcessingParameterString, QgsWkbTypes)

from ..deps import MissingDependency, require


class BuildCityGraph(QgsProcessingAlgorithm):
    ROADS, BUILDINGS, BLOCKS = "ROADS", "BUILDINGS", "BLOCKS"
    ROAD_FIELD, ROAD_CLASSES, MIN_AREA, EMPTY_BLOCKS = "ROAD_FIELD", "ROAD_CLASSES", "MIN_AREA", "EMPTY_BLOCKS"
    OUTPUT_BLOCKS, OUTPUT_BUILDINGS, OUTPUT_EDGES = "OUTPUT_BLOCKS", "OUTPUT_BUILDINGS", "OUTPUT_EDGES"
    EMPTY_CHOICES = ("auto", "known", "unknown")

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
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.ROADS, "Roads (centrelines)", [QgsProcessing.TypeVectorLine], optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.BUILDINGS, "Buildings", [QgsProcessing.TypeVectorPolygon], optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.BLOCKS, "Blocks (instead of roads, e.g. census blocks)", [QgsProcessing.TypeVectorPolygon],
            optional=True))
        self.addParameter(QgsProcessingParameterField(
            self.ROAD_FIELD, "Road class field", "highway", self.ROADS, optional=True))
        from ..engine.sources import DEFAULT_ROAD_CLASSES
        self.addParameter(QgsProcessingParameterString(
            self.ROAD_CLASSES, "Road classes that bound blocks (comma-separated)", ",".join(DEFAULT_ROAD_CLASSES)))
        self.addParameter(QgsProcessingParameterNumber(
            self.MIN_AREA, "Smallest block (m2)", QgsProcessingParameterNumber.Double, 500.0, minValue=0.0))
        self.addParameter(QgsProcessingParameterEnum(
            self.EMPTY_BLOCKS, "Empty blocks are", ["decided from land use and neighbours", "known to be empty",
                                                    "unmapped (unknown)"], defaultValue=0))
        self.addParameter(QgsProcessingParameterFeatureSink(self.OUTPUT_BLOCKS, "Blocks", QgsProcessing.TypeVectorPolygon))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT_BUILDINGS, "Buildings with blocks", QgsProcessing.TypeVectorPolygon, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT_EDGES, "Block edges", QgsProcessing.TypeVectorLine, optional=True))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        try:
            require(["numpy", "shapely", "osgeo"])
        except MissingDependency as err:
            raise QgsProcessingException(str(err)) from err
        from .. import qgis_io
        from ..engine.adjacency import AdjacencyOptions
        from ..engine.assign import KnownOptions
        from ..engine.blocks import BlockOptions
        from ..engine.citygraph import (BLOCK_FIELDS, BUILDING_FIELDS, EDGE_FIELDS, PrepareOptions, block_records,
                                        build_city_graph, building_records, edge_records)
        from ..engine.errors import InputError
        from ..engine.progress import Cancelled
        from ..engine.sources import SourceData

        # the engine repairs invalid geometries itself (make_valid) and counts them; OSM has many
        check = context.invalidGeometryCheck()
        context.setInvalidGeometryCheck(QgsFeatureRequest.GeometryNoCheck)
        try:
            roads = self.parameterAsSource(parameters, self.ROADS, context)
            buildings = self.parameterAsSource(parameters, self.BUILDINGS, context)
            blocks = self.parameterAsSource(parameters, self.BLOCKS, context)
        finally:
            context.setInvalidGeometryCheck(check)
        if roads is None and blocks is None:
            raise QgsProcessingException("Give a roads layer (or a blocks layer instead)")
        base, label = (blocks, "The blocks layer") if blocks is not None else (roads, "The roads layer")
        working = qgis_io.working_crs(base, label)
        output_crs = base.sourceCrs()
        data = SourceData(source_crs=output_crs.authid() or output_crs.toWkt(), working_crs=working.toWkt())
        classes = [c.strip() for c in self.parameterAsString(parameters, self.ROAD_CLASSES, context).split(",")
                   if c.strip()]
        road_field = self.parameterAsString(parameters, self.ROAD_FIELD, context)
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
            return {}
        empty = self.EMPTY_CHOICES[self.parameterAsEnum(parameters, self.EMPTY_BLOCKS, context)]
        options = PrepareOptions(blocks=BlockOptions(min_area_m2=self.parameterAsDouble(parameters, self.MIN_AREA,
                                                                                        context)),
                                 adjacency=AdjacencyOptions(), known=KnownOptions(policy=empty))

        def progress(fraction: float, message: str) -> None:
            if feedback.isCanceled():
                raise Cancelled()
            feedback.setProgress(100.0 * fraction)
            feedback.setProgressText(message)

        try:
            graph = build_city_graph(data, "city", options, progress)
        except Cancelled:
            return {}
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        summary = graph.summary()
        feedback.pushInfo(", ".join(f"{k}: {v:.1f}" if isinstance(v, float) else f"{k}: {v}"
                                    for k, v in summary.items()))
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
        from ..styles import BuildingStyler
        dest = getattr(self, "_buildings_dest", None)
        if dest and context.willLoadLayerOnCompletion(dest):
            self._styler = BuildingStyler()
            context.layerToLoadOnCompletionDetails(dest).setPostProcessor(self._styler.post_processor)
        return {}
