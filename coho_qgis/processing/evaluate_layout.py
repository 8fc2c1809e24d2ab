"""Processing algorithm *Evaluate layout*: a generated layout against the real buildings (paper Tab. 1)."""

from __future__ import annotations

import html

from qgis.core import (QgsProcessing, QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingOutputNumber, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterFileDestination)

from . import city_inputs

KEYS = ("cts", "ct_real", "ct_gen", "wd_5d", "wd_co", "overlap_pct", "out_block_pct", "n_blocks_scored")


class EvaluateLayout(QgsProcessingAlgorithm):
    GENERATED, REPORT = "GENERATED", "REPORT"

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
                "WD-CO (building counts), Overlap and Out-Blk (%). Scored blocks: every block whose real "
                "building data is known (a block without generated buildings counts as generated empty). Definitions: docs/metrics.md of the plugin's "
                "repository. Writes an HTML report.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=False, buildings_label="Real buildings")
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.GENERATED, "Generated buildings (with a height field)", [QgsProcessing.TypeVectorPolygon]))
        self.addParameter(QgsProcessingParameterFileDestination(self.REPORT, "Report", "HTML files (*.html)"))
        for key in KEYS:
            self.addOutput(QgsProcessingOutputNumber(key.upper(), key))

    @staticmethod
    def figure(graph, buildings) -> str:
        """The real and the generated buildings of the central blocks side by side, with a histogram of
        buildings per block, as base64 PNG text (the report is one self-contained file)."""
        import base64
        import io
        from ..engine.plots import Panel, plot_panels, real_panel
        generated = Panel("generated", [b[0] for b in buildings], [b[2] for b in buildings],
                          ["generated"] * len(buildings))
        buffer = io.BytesIO()
        plot_panels(graph, [real_panel(graph), generated], buffer, "COHO layout evaluation", counts=True)
        return base64.b64encode(buffer.getvalue()).decode("ascii")

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from .. import qgis_io
        from ..engine.errors import InputError
        from ..engine.evaluate import evaluate_layout
        from ..engine.assign import assign_to_faces, building_centroids
        from ..engine.sources import SourceData
        made = city_inputs.city_graph(self, parameters, context, feedback, progress_end=50.0)
        if made is None:
            return {}
        graph, working, _ = made
        generated_source = city_inputs.unchecked_source(self, parameters, self.GENERATED, context)
        if generated_source is None:
            raise QgsProcessingException("Give the generated buildings layer")
        qgis_io.require_crs(generated_source, "The generated buildings layer")
        data = SourceData()
        qgis_io.read_features(data, generated_source, "buildings",
                              qgis_io.transform(generated_source.sourceCrs(), working), feedback)
        owner = assign_to_faces(graph.blocks, building_centroids(data.buildings))   # the engine's own rule
        buildings = [(b, int(o), h) for b, o, h in zip(data.buildings, owner, data.heights) if o >= 0]
        generated = {b: True for b in range(graph.n_blocks)}     # the layer covers the city: no building = empty
        try:
            result = evaluate_layout(graph, buildings, generated)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        report = self.parameterAsFileOutput(parameters, self.REPORT, context)
        figure = self.figure(graph, buildings)
        rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{result[k]:.4g}</td></tr>" for k in KEYS)
        with open(report, "w", encoding="utf-8") as handle:
            handle.write("<html><head><meta charset='utf-8'><title>COHO layout evaluation</title></head><body>"
                         "<h2>COHO layout evaluation</h2><table border='1' cellpadding='4'>"
                         f"<tr><th>metric</th><th>value</th></tr>{rows}</table>"
                         "<p>CTS = CT_gen - CT_real: 0 is as diverse as the real city. Lower WD, Overlap and "
                         "Out-Blk are better.</p>"
                         f"<img alt='real and generated buildings of the central blocks' src='data:image/png;base64,"
                         f"{figure}' style='max-width:100%'></body></html>")
        feedback.pushInfo(", ".join(f"{k}: {result[k]:.4g}" for k in KEYS))
        feedback.pushInfo(f"Report: {report}")
        return {self.REPORT: report, **{k.upper(): float(result[k]) for k in KEYS}}
