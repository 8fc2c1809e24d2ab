"""Processing algorithm *Generate with style*: generation steered towards another city's blocks."""

from __future__ import annotations

from qgis.core import QgsProcessingParameterDefinition

from .generate_layout import GenerateLayout


class GenerateWithStyle(GenerateLayout):
    """*Generate layout* whose style city is required: the semantic manipulation tool of the paper."""

    def name(self) -> str:
        return "generatewithstyle"

    def displayName(self) -> str:  # noqa: N802
        return "Generate with style"

    def createInstance(self):  # noqa: N802
        return GenerateWithStyle()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Generates every block of the road network in the style of another city: each block is linked to "
                "'style strength' super nodes, copies of randomly drawn blocks of the style city (a COHO city graph "
                "GeoPackage made by 'python3 -m engine prepare'), which the graph masked autoencoder reads as known "
                "neighbours; they never reach the output. More links pull harder (measured in docs/style.md of "
                "the plugin's repository). Output as Generate layout. Needs python3-torch.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        super().initAlgorithm(config)
        style = self.parameterDefinition(self.STYLE_CITY)
        style.setFlags(style.flags() & ~QgsProcessingParameterDefinition.FlagOptional)
        style.setDescription("Style city (COHO city graph .gpkg)")
