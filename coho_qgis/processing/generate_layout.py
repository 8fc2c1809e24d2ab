"""Processing algorithm *Generate layout*: every block generated, from roads alone or a share of seeds."""

from __future__ import annotations

from qgis.core import QgsProcessingParameterNumber

from . import city_inputs, style_city
from .layout_tool import OUTPUT_HELP, LayoutTool
from ..engine.generation.options import STYLE_STRENGTH


class GenerateLayout(LayoutTool):
    PRIOR_FRACTION, STYLE_STRENGTH = "PRIOR_FRACTION", "STYLE_STRENGTH"
    STYLE_CITY, STYLE_ROADS, STYLE_BUILDINGS = style_city.STYLE_CITY, style_city.STYLE_ROADS, style_city.STYLE_BUILDINGS
    #: whether a style city must be given (Generate with style)
    STYLE_REQUIRED = False
    #: where the bar stands when a style city is made and coded
    STYLE_END = 12.0

    def name(self) -> str:
        return "generatelayout"

    def displayName(self) -> str:  # noqa: N802
        return "Generate layout"

    def createInstance(self):  # noqa: N802
        return GenerateLayout()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Generates a building layout with heights for every block of the road network (or of a blocks "
                "layer, e.g. census blocks). With seed buildings and a prior fraction above 0, that share of the "
                "blocks with buildings keeps them as priors and guides the rest. With a style city (a file made by "
                "Build city graph, or the style city's roads and buildings layers), every block is linked to that "
                "many super nodes copying the style city's blocks, which steers the layout towards its style "
                f"(semantic manipulation).\n\n{city_inputs.OSM_LAYERS}\n\n{OUTPUT_HELP}\n\nNeeds python3-torch.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=True, buildings_label="Seed buildings")
        self.addParameter(QgsProcessingParameterNumber(
            self.PRIOR_FRACTION, "Share of the blocks with seed buildings kept", QgsProcessingParameterNumber.Double,
            0.0, minValue=0.0, maxValue=1.0))
        style_city.add_style_parameters(self)
        self.addParameter(QgsProcessingParameterNumber(self.STYLE_STRENGTH, "Style strength (super nodes per block)",
                                                       defaultValue=STYLE_STRENGTH, minValue=0, maxValue=32))
        self.add_layout_parameters()

    def checkParameterValues(self, parameters, context):  # noqa: N802
        problem = style_city.style_problem(self, parameters, context, self.STYLE_REQUIRED)
        if problem:
            return False, problem
        return super().checkParameterValues(parameters, context)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from qgis.core import QgsProcessingException
        self.load_native_modules()           # before the engine's imports (``threads``)
        problem = style_city.style_problem(self, parameters, context, self.STYLE_REQUIRED)
        if problem:
            raise QgsProcessingException(problem)
        fraction = self.parameterAsDouble(parameters, self.PRIOR_FRACTION, context)
        style, models, start = None, None, 0.0
        if style_city.wanted(self, parameters, context):
            models = self.models(parameters, context, gmae_needed=self.method(parameters, context) != "random")
            style = style_city.style_source(self, parameters, context, feedback, models[0],
                                            self.parameterAsInt(parameters, self.SEED, context), self.STYLE_END)
            start = self.STYLE_END
        options = self.generation_options(
            parameters, context, keep_existing=False, prior_fraction=fraction,
            style_strength=self.parameterAsInt(parameters, self.STYLE_STRENGTH, context) if style is not None else 0)
        return self.run_layout(parameters, context, feedback, options, style=style, models=models,
                               progress_start=start)
