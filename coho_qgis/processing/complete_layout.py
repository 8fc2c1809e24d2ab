"""Processing algorithm *Complete layout*: keep the existing buildings, generate the blocks that have none."""

from __future__ import annotations

from . import city_inputs
from .layout_tool import LayoutTool


class CompleteLayout(LayoutTool):
    def name(self) -> str:
        return "completelayout"

    def displayName(self) -> str:  # noqa: N802
        return "Complete layout"

    def createInstance(self):  # noqa: N802
        return CompleteLayout()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Completes partial building data: every block that holds buildings keeps them (source = prior); "
                "every other block gets a generated layout with heights (source = generated), the most confident "
                "blocks first (COHO's priority schedule, T steps), each guided by its neighbours through the graph "
                "masked autoencoder. Output in the roads' CRS: building_id, block_id, height (m), source, "
                "confidence, step. Needs python3-torch.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=False, buildings_label="Existing buildings")
        self.add_layout_parameters()

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        return self.run_layout(parameters, context, feedback, keep_existing=True, prior_fraction=None)
