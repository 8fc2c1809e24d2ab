"""Processing algorithm *Regenerate area*: a planner's area redesigned in its real surroundings, in variants
(the command line's ``generate --regenerate-area --variants K``)."""

from __future__ import annotations

from qgis.core import (QgsProcessing, QgsProcessingContext, QgsProcessingException,
                       QgsProcessingParameterBoolean, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterFileDestination, QgsProcessingParameterNumber, QgsProject)

from . import city_inputs
from .. import qgis_io
from ..reprojection import describe
from .layout_tool import LayoutTool
from ..engine.generation.options import MAX_VARIANTS


class RegenerateArea(LayoutTool):
    AREA, FILL_EMPTY, VARIANTS, OUTPUT_VARIANTS = "AREA", "FILL_EMPTY", "VARIANTS", "OUTPUT_VARIANTS"

    def name(self) -> str:
        return "regeneratearea"

    def displayName(self) -> str:  # noqa: N802
        return "Regenerate area"

    def createInstance(self):  # noqa: N802
        return RegenerateArea()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Redesigns an area in its real surroundings: every block whose centroid lies inside the area's "
                "polygons is generated anew (its existing buildings left out), in the style of the blocks around "
                "it; every other building is kept exactly as it is, and no other block is generated. Blocks of "
                "the area known to be empty (parks, rail land, empty blocks among mapped ones) stay empty unless "
                "'Fill empty blocks of the area too'. The area is any polygon layer; to regenerate blocks you "
                "selected on the map, give the blocks layer of Build city graph with 'Selected features only'.\n\n"
                "Variants: K layouts from seeds S .. S + K - 1, written into one GeoPackage as the layers buildings, "
                "buildings_2, ... (and blocks, blocks_2, ...), in the working (metric) CRS as the command line "
                "writes them, each added to the project styled by height.\n\n"
                f"{city_inputs.OSM_LAYERS}\n\nNeeds python3-torch (and python3-xgboost to predict heights).")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=True, buildings_label="Existing buildings")
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.AREA, "Area to regenerate (polygons; or the selected blocks of a blocks layer)",
            [QgsProcessing.TypeVectorPolygon]))
        self.addParameter(QgsProcessingParameterBoolean(
            self.FILL_EMPTY, "Fill empty blocks of the area too (a park or rail land being redeveloped)",
            defaultValue=False))
        self.addParameter(QgsProcessingParameterNumber(self.VARIANTS, "Variants", defaultValue=3, minValue=1,
                                                       maxValue=MAX_VARIANTS))
        self.add_layout_parameters()
        self.removeParameter(self.FILL_OPEN_SPACE)           # a redesign fills only the area (FILL_EMPTY)
        self.removeParameter(self.OUTPUT)
        self.addParameter(QgsProcessingParameterFileDestination(self.OUTPUT_VARIANTS, "Variants (GeoPackage)",
                                                                "GeoPackage (*.gpkg)"))

    def area_blocks(self, parameters, context, graph, working):
        """(bool per block) the blocks whose centroid lies inside the area's polygons (in ``working``)."""
        from shapely import wkb
        from shapely.ops import unary_union
        from ..engine.generation.area import blocks_in_polygons
        from ..engine.common.errors import InputError
        source = self.parameterAsSource(parameters, self.AREA, context)
        if source is None:
            raise QgsProcessingException("Give the area to regenerate")
        to_working = qgis_io.transform(source.sourceCrs(), working)
        parts, unmapped = [], 0
        for feature in source.getFeatures():
            geometry = feature.geometry()
            if geometry.isNull() or geometry.isEmpty():
                continue
            geometry = to_working.geometry(geometry)
            if geometry is None:
                unmapped += 1
                continue
            shape = wkb.loads(bytes(geometry.asWkb()))
            parts.append(shape if shape.is_valid else shape.buffer(0))
        if unmapped:                     # a smaller area than the one drawn would be redesigned: refused
            raise QgsProcessingException(
                f"{unmapped} of the area's polygons cannot be transformed from {describe(source.sourceCrs())} "
                "to the city's working CRS (a coordinate outside that CRS's domain?)")
        if not parts:
            raise QgsProcessingException("The area holds no polygon (with 'Selected features only': select some)")
        try:
            return blocks_in_polygons(graph, unary_union(parts), "The area")
        except InputError as err:
            raise QgsProcessingException(str(err)) from err

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self.load_native_modules()           # before the engine's imports (``threads``)
        from ..engine.common.errors import InputError
        from ..engine.generation.layout_file import write_layouts
        from ..engine.generation.schema import variant_layers
        from ..styles import write_style_beside
        output = self.parameterAsFileOutput(parameters, self.OUTPUT_VARIANTS, context)
        options = self.generation_options(
            parameters, context, fill_empty=self.parameterAsBool(parameters, self.FILL_EMPTY, context),
            variants=self.parameterAsInt(parameters, self.VARIANTS, context))
        graph, _, _, run, area = self.layouts(
            parameters, context, feedback, options,
            regenerate=lambda graph, working: self.area_blocks(parameters, context, graph, working))
        try:
            write_layouts(output, graph, run.layouts)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        layouts, variants, seed = run.layouts, options.variants, options.seed
        feedback.pushInfo(f"Regenerated {len(layouts[0].generated_blocks)} of the area's {int(area.sum())} blocks (the others are known "
                          f"to be empty) in {variants} variants, seeds {seed} to {seed + variants - 1}; every other "
                          f"building kept: {sum(o >= 0 for o in layouts[0].origin)}")
        for k in range(1, variants + 1):
            layer = f"{output}|layername={variant_layers(k)[0]}"
            write_style_beside(layer)
            details = QgsProcessingContext.LayerDetails(f"variant {k}", QgsProject.instance(), self.OUTPUT_VARIANTS)
            context.addLayerToLoadOnCompletion(layer, details)
        return {self.OUTPUT_VARIANTS: output}
