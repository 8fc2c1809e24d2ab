"""Processing algorithm *Learn from this city*: the GMAE fine-tuned on a city's known blocks, as a model file
(``engine.generation.adapt``; the command line's ``adapt``)."""

from __future__ import annotations

from qgis.core import (QgsProcessingException, QgsProcessingParameterDefinition,
                       QgsProcessingParameterFileDestination, QgsProcessingParameterNumber)

from . import city_inputs
from .layout_tool import ModelTool


class LearnFromCity(ModelTool):
    OUTPUT = "OUTPUT"
    STEPS, SEED = "STEPS", "SEED"
    GRAPH_END = 30.0

    def name(self) -> str:
        return "learnfromcity"

    def displayName(self) -> str:  # noqa: N802
        return "Learn from this city"

    def group(self) -> str:
        return "Layouts"

    def groupId(self) -> str:  # noqa: N802
        return "layouts"

    def createInstance(self):  # noqa: N802
        return LearnFromCity()

    def shortHelpString(self) -> str:  # noqa: N802
        from ..engine.generation.adapt import AdaptConfig
        config = AdaptConfig()
        return ("Fine-tunes the GMAE on the known part of this city: its blocks with buildings (and those known "
                "to be empty) are the training data of the GMAE's own task, predicting hidden blocks from their "
                f"neighbours. A fifth of the city's 1 km cells is held aside to stop early (the weights with the "
                f"lowest held-aside loss are kept, at most {config.steps} steps); the city's known blocks join the "
                "layouts generation draws from. The output is a GMAE model file for the GMAE model parameter of "
                "Complete layout and Generate layout (with the same block VAE; the file records which). The log "
                "gives the held-aside loss before and after. What it changes and costs: docs/adapt.md of the "
                f"plugin's repository. A city with fewer than {config.min_blocks} known blocks is refused.\n\n"
                f"{city_inputs.OSM_LAYERS}\n\nNeeds python3-torch.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        from ..engine.generation.adapt import AdaptConfig
        city_inputs.add_city_parameters(self, blocks=True, buildings_label="Existing buildings")
        self.add_model_parameters()
        steps = QgsProcessingParameterNumber(self.STEPS, "Training steps at most", defaultValue=AdaptConfig.steps,
                                             minValue=1, maxValue=100000)
        steps.setFlags(steps.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(steps)
        self.addParameter(QgsProcessingParameterNumber(self.SEED, "Random seed", defaultValue=AdaptConfig.seed,
                                                       minValue=0))
        self.addParameter(QgsProcessingParameterFileDestination(self.OUTPUT, "Adapted GMAE model",
                                                                "COHO GMAE model (*.pt)"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self.load_native_modules()
        from ..engine.generation.adapt import AdaptConfig, adapt_gmae, adapted_line
        from ..engine.common.errors import InputError
        from ..engine.common.progress import Cancelled
        from ..engine.models.gmae_model import save_gmae
        output = self.parameterAsFileOutput(parameters, self.OUTPUT, context)
        bvae, gmae = self.models(parameters, context)
        graph, _, _ = city_inputs.city_graph(self, parameters, context, feedback, progress_end=self.GRAPH_END)
        feedback.setProgressText("adapting the GMAE")
        config = AdaptConfig(steps=self.parameterAsInt(parameters, self.STEPS, context),
                             seed=self.parameterAsInt(parameters, self.SEED, context))
        try:
            model, record = adapt_gmae(graph, bvae, gmae, config,
                                       city_inputs.engine_progress(feedback, self.GRAPH_END, 100.0))
        except Cancelled:
            raise city_inputs.cancelled() from None
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        try:
            save_gmae(output, model, model.meta, model.bank, model.bvae_sha256)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        feedback.pushInfo(adapted_line(record))
        return {self.OUTPUT: output}
