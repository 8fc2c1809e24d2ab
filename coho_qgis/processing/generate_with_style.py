"""Processing algorithm *Generate with style*: generation steered towards another city's blocks."""

from __future__ import annotations

from . import city_inputs
from .generate_layout import GenerateLayout
from .layout_tool import OUTPUT_HELP


class GenerateWithStyle(GenerateLayout):
    """*Generate layout* whose style city is required: the semantic manipulation tool of the paper."""

    STYLE_REQUIRED = True

    def name(self) -> str:
        return "generatewithstyle"

    def displayName(self) -> str:  # noqa: N802
        return "Generate with style"

    def createInstance(self):  # noqa: N802
        return GenerateWithStyle()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Generates every block of the road network in the style of another city: each block is linked to "
                "'style strength' super nodes, copies of randomly drawn blocks of the style city, which the graph "
                "masked autoencoder reads as known neighbours; they never reach the output. More links pull harder "
                "(measured in docs/style.md of the plugin's repository).\n\nThe style city (required) is either a "
                "file made by Build city graph (its 'City graph file' output, or a GeoPackage holding its Blocks "
                "and Buildings with blocks layers; also 'python3 -m engine prepare') or its roads and buildings "
                f"layers.\n\n{city_inputs.OSM_LAYERS}\n\n{OUTPUT_HELP}\n\nNeeds python3-torch.")
