"""Processing algorithm *Complete layout*: keep the existing buildings, generate the blocks that have none."""

from __future__ import annotations

from qgis.core import QgsProcessingParameterBoolean

from . import city_inputs
from .layout_tool import OUTPUT_HELP, LayoutTool
from ..engine.generation.options import GenerationOptions as Defaults


class CompleteLayout(LayoutTool):
    def name(self) -> str:
        return "completelayout"

    def displayName(self) -> str:  # noqa: N802
        return "Complete layout"

    def createInstance(self):  # noqa: N802
        return CompleteLayout()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Completes partial building data: every input building is kept (source = prior in its block; "
                "unassigned where it stands in no block, e.g. in a face larger than the largest block), with its "
                "id in source_id and its missing height predicted (height_src says how); every other block gets a "
                "generated layout with heights (source = generated), the most confident blocks first (COHO's "
                "priority schedule, T steps), each guided by its neighbours through the graph masked autoencoder. "
                "Blocks the data marks as open space (parks, water, cemeteries, pitches) stay empty unless 'Fill "
                "open space too'. Blocks come from the roads, or from a blocks layer (e.g. census blocks).\n\n"
                f"{city_inputs.OSM_LAYERS}\n\n{OUTPUT_HELP}\n\nNeeds python3-torch (and python3-xgboost to "
                "predict heights).")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=True, buildings_label="Existing buildings")
        self.add_layout_parameters()
        self.addParameter(QgsProcessingParameterBoolean(
            self.ADAPT, "Adapt the GMAE to this city first (as Learn from this city does, kept in memory)",
            defaultValue=Defaults.adapt))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        return self.run_layout(parameters, context, feedback, self.generation_options(parameters, context))
