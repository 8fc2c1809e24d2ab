"""Processing algorithm *Generate layout*: every block generated, from roads alone or a share of seeds."""

from __future__ import annotations

from qgis.core import QgsProcessingException, QgsProcessingParameterFile, QgsProcessingParameterNumber

from . import city_inputs
from .layout_tool import LayoutTool


class GenerateLayout(LayoutTool):
    PRIOR_FRACTION, STYLE_CITY, STYLE_STRENGTH = "PRIOR_FRACTION", "STYLE_CITY", "STYLE_STRENGTH"

    def name(self) -> str:
        return "generatelayout"

    def displayName(self) -> str:  # noqa: N802
        return "Generate layout"

    def createInstance(self):  # noqa: N802
        return GenerateLayout()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Generates a building layout with heights for every block of the road network. With seed buildings "
                "and a prior fraction above 0, that share of the blocks with buildings keeps them as priors and "
                "guides the rest. With a style city (a COHO city graph GeoPackage made by 'python3 -m engine "
                "prepare'), every block is linked to that many super nodes copying the style city's blocks, which "
                "steers the layout towards its style (semantic manipulation). Output as Complete layout. Needs "
                "python3-torch.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=False, buildings_label="Seed buildings")
        self.addParameter(QgsProcessingParameterNumber(
            self.PRIOR_FRACTION, "Share of the blocks with seed buildings kept", QgsProcessingParameterNumber.Double,
            0.0, minValue=0.0, maxValue=1.0))
        self.addParameter(QgsProcessingParameterFile(
            self.STYLE_CITY, "Style city (COHO city graph .gpkg, optional)", extension="gpkg", optional=True))
        self.addParameter(QgsProcessingParameterNumber(self.STYLE_STRENGTH, "Style strength (super nodes per block)",
                                                       defaultValue=4, minValue=0, maxValue=32))
        self.add_layout_parameters()

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        fraction = self.parameterAsDouble(parameters, self.PRIOR_FRACTION, context)
        style_city = self.parameterAsFile(parameters, self.STYLE_CITY, context)
        style, models = None, None
        if style_city:
            from ..engine.citygraph import read_city_graph
            from ..engine.errors import InputError
            from ..engine.style import StyleSource
            from ..engine.train_gmae import city_codes
            models = self.models(parameters, context)
            try:
                other = read_city_graph(style_city)
                style = StyleSource.from_codes(city_codes(other, models[0]), occupied=other.n_buildings_per_block > 0)
            except InputError as err:
                raise QgsProcessingException(str(err)) from err
        return self.run_layout(parameters, context, feedback, keep_existing=False, prior_fraction=fraction,
                               style=style, style_strength=self.parameterAsInt(parameters, self.STYLE_STRENGTH, context),
                               models=models)
