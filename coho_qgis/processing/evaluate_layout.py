"""Processing algorithm *Evaluate layout*: a generated layout against the real buildings (paper Tab. 1)."""

from __future__ import annotations

import html

from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingOutputNumber,
                       QgsProcessingParameterFeatureSource, QgsProcessingParameterFileDestination)

from . import city_inputs
from .base import CohoAlgorithm
from ..threads import EVALUATE_MODULES

KEYS = ("cts", "ct_real", "ct_gen", "wd_5d", "wd_co", "overlap_pct", "out_block_pct", "n_blocks_scored")
#: blocks left out of the scores: holding kept buildings; open space left empty
EXTRA_KEYS = ("n_blocks_kept", "n_blocks_open_space")
#: a COHO layout's ``source`` values of kept (not generated) buildings (docs/outputs.md)
KEPT_SOURCES = ("prior", "unassigned")


def open_space_blocks(graph) -> list:
    """The open-space blocks (``engine.graph.assign.open_space_blocks``, the engine's one rule) as block ids."""
    import numpy as np
    from ..engine.graph.assign import open_space_blocks as open_space_mask
    return [int(b) for b in np.flatnonzero(open_space_mask(graph))]


class EvaluateLayout(CohoAlgorithm):
    GENERATED, REPORT = "GENERATED", "REPORT"
    NATIVE_MODULES = EVALUATE_MODULES

    def name(self) -> str:
        return "evaluatelayout"

    def displayName(self) -> str:  # noqa: N802
        return "Evaluate layout"

    def group(self) -> str:
        return "Layouts"

    def groupId(self) -> str:  # noqa: N802
        return "layouts"

    def createInstance(self):  # noqa: N802
        return EvaluateLayout()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Scores generated buildings against the real ones, block by block (blocks from the roads): CTS "
                "(context score: over-similar > 0, over-diverse < 0), CT of both, WD-5D (positions, sizes, heights), "
                "WD-CO (building counts), Overlap and Out-Blk (%). Scored blocks: the generated blocks whose real "
                "building data is known. With a COHO layout (its 'source' field), a block holding a kept building "
                "(source prior or unassigned) was not generated and is left out, and so is an empty open-space "
                "block (parks, water: left empty by the layout tools); every other block counts as generated "
                "(one without buildings as generated empty). A layer without a 'source' field is scored over every "
                "block. Kept buildings still count as the neighbours of generated blocks in CT. Definitions: "
                "docs/metrics.md of the plugin's repository. Writes an HTML report that says which blocks it "
                f"scored.\n\n{city_inputs.OSM_LAYERS}")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=False, buildings_label="Real buildings")
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.GENERATED, "Generated buildings (a COHO layout, or any layer with a height field)",
            [QgsProcessing.TypeVectorPolygon]))
        self.addParameter(QgsProcessingParameterFileDestination(self.REPORT, "Report", "HTML files (*.html)"))
        for key in KEYS + EXTRA_KEYS:
            self.addOutput(QgsProcessingOutputNumber(key.upper(), key))

    @staticmethod
    def figure(graph, buildings) -> str:
        """The real and the generated buildings of the central blocks side by side, with a histogram of
        buildings per block, as base64 PNG text (the report is one self-contained file)."""
        import base64
        import io
        from ..engine.evaluation.plots import Panel, plot_panels, real_panel
        generated = Panel("layout", [b[0] for b in buildings], [b[2] for b in buildings],
                          [b[3] or "generated" for b in buildings])
        buffer = io.BytesIO()
        plot_panels(graph, [real_panel(graph), generated], buffer, "COHO layout evaluation", counts=True)
        return base64.b64encode(buffer.getvalue()).decode("ascii")

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self.load_native_modules()           # before the engine's imports (``threads``)
        from .. import qgis_io
        from ..engine.common.errors import InputError
        from ..engine.evaluation.evaluate import evaluate_layout
        from ..engine.graph.assign import assign_to_faces, building_centroids
        from ..engine.common.files import write_text
        from ..engine.reading.source_data import SourceData
        graph, working, _ = city_inputs.city_graph(self, parameters, context, feedback, progress_end=50.0)
        generated_source = city_inputs.unchecked_source(self, parameters, self.GENERATED, context)
        if generated_source is None:
            raise QgsProcessingException("Give the generated buildings layer")
        qgis_io.require_crs(generated_source, "The generated buildings layer")
        data, parts = SourceData(), {}
        qgis_io.read_features(data, generated_source, "buildings",
                              qgis_io.transform(generated_source.sourceCrs(), working), feedback,
                              progress=city_inputs.engine_progress(feedback, 50.0, 70.0), feature_parts=parts)
        if feedback.isCanceled():
            raise city_inputs.cancelled()
        owner = assign_to_faces(graph.blocks, building_centroids(data.buildings))   # the engine's own rule
        sources = self.building_sources(generated_source, parts, len(data.buildings))
        buildings = [(b, int(o), h, src) for b, o, h, src in zip(data.buildings, owner, data.heights,
                                                                 sources or [""] * len(data.buildings)) if o >= 0]
        generated, left_out = self.generated_blocks(graph, buildings, sources is not None)
        try:
            result = evaluate_layout(graph, buildings, generated)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        result.update(left_out)
        report = self.parameterAsFileOutput(parameters, self.REPORT, context)
        figure = self.figure(graph, buildings)
        rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{result[k]:.4g}</td></tr>" for k in KEYS)
        scope = html.escape(self.scope_text(result, sources is not None))
        if feedback.isCanceled():
            raise city_inputs.cancelled()
        try:                                 # complete or not at all
            write_text(report, "<html><head><meta charset='utf-8'><title>COHO layout evaluation</title></head><body>"
                       "<h2>COHO layout evaluation</h2>"
                       f"<p id='scored-blocks'>{scope}</p><table border='1' cellpadding='4'>"
                       f"<tr><th>metric</th><th>value</th></tr>{rows}</table>"
                       "<p>CTS = CT_gen - CT_real: 0 is as diverse as the real city. Lower WD, Overlap and "
                       "Out-Blk are better.</p>"
                       f"<img alt='real and generated buildings of the central blocks' src='data:image/png;base64,"
                       f"{figure}' style='max-width:100%'></body></html>")
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        feedback.pushInfo(self.scope_text(result, sources is not None))
        feedback.pushInfo(", ".join(f"{k}: {result[k]:.4g}" for k in KEYS))
        feedback.pushInfo(f"Report: {report}")
        return {self.REPORT: report, **{k.upper(): float(result[k]) for k in KEYS + EXTRA_KEYS}}

    @staticmethod
    def building_sources(source, parts, count: int):
        """The ``source`` value of each building read (by its feature's parts), or None where the layer has
        no ``source`` field (not a COHO layout)."""
        from qgis.core import QgsFeatureRequest
        names = {f.name().lower(): f.name() for f in source.fields()}
        if "source" not in names:
            return None
        field = names["source"]
        values = [""] * count
        request = QgsFeatureRequest().setFlags(QgsFeatureRequest.NoGeometry).setSubsetOfAttributes([field],
                                                                                                     source.fields())
        for feature in source.getFeatures(request):
            for i in parts.get(feature.id(), ()):
                value = feature[field]
                values[i] = "" if value is None else str(value)
        return values

    @staticmethod
    def generated_blocks(graph, buildings, has_sources: bool):
        """The blocks to score ({block: True}) and the counts of those left out. With sources: a block with a
        kept building was not generated; an empty open-space block was left empty; every other block was
        generated (empty where it holds no building). Without: every block."""
        if not has_sources:
            return {b: True for b in range(graph.n_blocks)}, {"n_blocks_kept": 0, "n_blocks_open_space": 0}
        kept = {o for _, o, _, src in buildings if src in KEPT_SOURCES}
        occupied = {o for _, o, _, _ in buildings}
        open_space = set(open_space_blocks(graph)) - occupied
        generated = {b: True for b in range(graph.n_blocks) if b not in kept and b not in open_space}
        return generated, {"n_blocks_kept": len(kept), "n_blocks_open_space": len(open_space)}

    @staticmethod
    def scope_text(result, has_sources: bool) -> str:
        """Which blocks the scores are of, in words (the report's first line)."""
        scored = int(result["n_blocks_scored"])
        if not has_sources:
            return (f"Scored: {scored} blocks whose real building data is known. The generated layer has no "
                    "'source' field, so every block counts as generated (a block without buildings as generated "
                    "empty).")
        return (f"Scored: the {scored} generated blocks whose real building data is known. Left out: "
                f"{int(result['n_blocks_kept'])} blocks holding kept buildings (source prior or unassigned: real "
                f"buildings, not generated) and {int(result['n_blocks_open_space'])} empty open-space blocks "
                "(parks, water: left empty, not generated).")
