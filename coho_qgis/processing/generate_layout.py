"""Processing algorithm *Generate layout*: every block generated, from roads alone or a share of seeds."""

from __future__ import annotations

from qgis.core import QgsProcessingParameterNumber

from . import city_inputs
from .layout_tool import LayoutTool


class GenerateLayout(LayoutTool):
    PRIOR_FRACTION = "PRIOR_FRACTION"

    def name(self) -> str:
        return "generatelayout"

    def displayName(self) -> str:  # noqa: N802
        return "Generate layout"

    def createInstance(self):  # noqa: N802
        return GenerateLayout()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Generates a building layout with heights for every block of the road network. With seed buildings "
                "and a prior fraction above 0, that share of the blocks with buildings keeps them as priors and "
                "guides the rest. Output as Complete layout. Needs python3-torch.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=False, buildings_label="Seed buildings")
        self.addParameter(QgsProcessingParameterNumber(
            self.PRIOR_FRACTION, "Share of the blocks with seed buildings kept", QgsProcessingParameterNumber.Double,
            0.0, minValue=0.0, maxValue=1.0))
        self.add_layout_parameters()

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        fraction = self.parameterAsDouble(parameters, self.PRIOR_FRACTION, context)
        return self.run_layout(parameters, context, feedback, keep_existing=False, prior_fraction=fraction)
