"""Processing algorithm *Socio-economic probe*: which blocks the GMAE's features place with disadvantaged tracts."""

from __future__ import annotations

from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingParameterBoolean,
                       QgsProcessingParameterEnum, QgsProcessingParameterFeatureSink,
                       QgsProcessingParameterFeatureSource, QgsProcessingParameterField, QgsProcessingParameterNumber,
                       QgsWkbTypes)

from . import city_inputs
from .layout_tool import LayoutTool

FIELDS = [("block_id", "int"), ("p_disadvantaged", "real"), ("predicted", "int"), ("label", "int"), ("fold", "int"),
          ("value", "real")]


class SocioProbe(LayoutTool):
    LABELS, FIELD, LOW, HIGH, HIGHER, CLASSIFIER = "LABELS", "FIELD", "LOW", "HIGH", "HIGHER_IS_DISADVANTAGED", \
        "CLASSIFIER"
    CLASSIFIERS = ("svm", "xgboost")

    def name(self) -> str:
        return "socioprobe"

    def displayName(self) -> str:  # noqa: N802
        return "Socio-economic probe"

    def group(self) -> str:
        return "Analysis"

    def groupId(self) -> str:  # noqa: N802
        return "analysis"

    def createInstance(self):  # noqa: N802
        return SocioProbe()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Labels blocks from polygons such as census tracts (below the low quantile of the field: one class, "
                "above the high quantile: the other) and trains a classifier on the GMAE's context features of each "
                "block, validated by cross-validation grouped by label polygon. Output: blocks with p_disadvantaged "
                "(out of fold), predicted, label, fold and the joined value. The log reports balanced accuracy and "
                "AUC beside two baselines (block shape alone, building statistics). A screening aid, not a verdict.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=False)
        self.addParameter(QgsProcessingParameterFeatureSource(self.LABELS, "Label polygons (e.g. census tracts)",
                                                              [QgsProcessing.TypeVectorPolygon]))
        self.addParameter(QgsProcessingParameterField(self.FIELD, "Indicator field", parentLayerParameterName=self.LABELS,
                                                      type=QgsProcessingParameterField.Numeric))
        self.addParameter(QgsProcessingParameterNumber(self.LOW, "Low quantile", QgsProcessingParameterNumber.Double,
                                                       1 / 3, minValue=0.01, maxValue=0.99))
        self.addParameter(QgsProcessingParameterNumber(self.HIGH, "High quantile", QgsProcessingParameterNumber.Double,
                                                       2 / 3, minValue=0.01, maxValue=0.99))
        self.addParameter(QgsProcessingParameterBoolean(self.HIGHER, "High values are disadvantaged (e.g. poverty)",
                                                        defaultValue=False))
        self.addParameter(QgsProcessingParameterEnum(self.CLASSIFIER, "Classifier", list(self.CLASSIFIERS),
                                                     defaultValue=0))
        self.add_model_parameters()
        self.addParameter(QgsProcessingParameterFeatureSink(self.OUTPUT, "Probe", QgsProcessing.TypeVectorPolygon))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self.load_native_modules()           # before the engine's imports (``threads``)
        import numpy as np
        from .. import qgis_io
        from ..engine.common.errors import InputError
        from ..engine.evaluation.probe import label_blocks, probe_city
        bvae, gmae = self.models(parameters, context)
        graph, working, output_crs = city_inputs.city_graph(self, parameters, context, feedback, progress_end=40.0)
        source = city_inputs.unchecked_source(self, parameters, self.LABELS, context)
        qgis_io.require_crs(source, "The label layer")
        field = self.parameterAsString(parameters, self.FIELD, context)
        polygons, values = qgis_io.polygons_with_values(source, field, qgis_io.transform(source.sourceCrs(), working))
        try:
            labels = label_blocks(graph, polygons, np.array(values), self.parameterAsDouble(parameters, self.LOW, context),
                                  self.parameterAsDouble(parameters, self.HIGH, context),
                                  self.parameterAsBool(parameters, self.HIGHER, context))
            kind = self.CLASSIFIERS[self.parameterAsEnum(parameters, self.CLASSIFIER, context)]
            result = probe_city(graph, labels, bvae, gmae, kind, self.parameterAsInt(parameters, self.SEED, context)
                                if self.SEED in parameters else 0)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        if feedback.isCanceled():
            raise city_inputs.cancelled()
        for name, scores in result["scores"].items():
            feedback.pushInfo(f"{name}: balanced accuracy {scores['balanced_accuracy']:.3f}, AUC {scores['auc']:.3f}, "
                              f"{scores['n_blocks']} blocks in {scores['n_groups']} polygons")
        probability, fold = result["gmae"]["probability"], result["gmae"]["fold"]
        fields = qgis_io.qgs_fields(FIELDS)
        records = ((graph.blocks[b], [b, float(probability[b]) if np.isfinite(probability[b]) else None,
                                      int(probability[b] >= 0.5) if np.isfinite(probability[b]) else None,
                                      int(labels.label[b]) if labels.label[b] >= 0 else None,
                                      int(fold[b]) if fold[b] >= 0 else None, float(labels.value[b])])
                   for b in range(graph.n_blocks))
        with qgis_io.Outputs(self, parameters, context) as outputs:
            dest = outputs.write(self.OUTPUT, fields, QgsWkbTypes.Polygon, output_crs, records,
                                 qgis_io.transform(working, output_crs), feedback,
                                 city_inputs.engine_progress(feedback, 90.0, 100.0), graph.n_blocks)
        self._probe_dest = dest
        return {self.OUTPUT: dest, **{f"{k.upper()}_BALANCED_ACCURACY": v["balanced_accuracy"]
                                      for k, v in result["scores"].items()}}

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        from ..styles import attach_style, probability_style
        attach_style(self, context, getattr(self, "_probe_dest", None), probability_style)
        return {}
