"""What *Complete layout* and *Generate layout* share: models, schedule, the buildings output."""

from __future__ import annotations

from qgis.core import (QgsProcessing, QgsProcessingAlgorithm, QgsProcessingException, QgsProcessingParameterBoolean,
                       QgsProcessingParameterDefinition, QgsProcessingParameterEnum, QgsProcessingParameterFeatureSink,
                       QgsProcessingParameterFile, QgsProcessingParameterNumber, QgsWkbTypes)

from . import city_inputs

BUILDING_FIELDS = [("building_id", "int"), ("block_id", "int"), ("height", "real"), ("source", "str"),
                   ("confidence", "real"), ("step", "int")]


class LayoutTool(QgsProcessingAlgorithm):
    BVAE_MODEL, GMAE_MODEL, STEPS, SCHEDULE, SEED, OUTPUT = "BVAE_MODEL", "GMAE_MODEL", "STEPS", "SCHEDULE", "SEED", \
        "OUTPUT"
    METHOD, TIDY, CODES = "METHOD", "TIDY", "CODES"
    SCHEDULES = ("cosine", "linear", "log")
    METHODS = ("gmae", "random", "copy", "independent")     # engine.layout.METHODS, without importing torch
    CODE_SOURCES = ("pool", "bins")                         # engine.layout.CODE_SOURCES
    CODE_CHOICES = ("automatic",) + CODE_SOURCES             # automatic: pool, or bins with a style city

    def group(self) -> str:
        return "Layouts"

    def groupId(self) -> str:  # noqa: N802
        return "layouts"

    def add_model_parameters(self) -> None:
        self.addParameter(QgsProcessingParameterFile(
            self.BVAE_MODEL, "Block VAE model (empty: the shipped one)", extension="pt", optional=True))
        self.addParameter(QgsProcessingParameterFile(
            self.GMAE_MODEL, "GMAE model (empty: the shipped one)", extension="pt", optional=True))

    def add_layout_parameters(self) -> None:
        self.add_model_parameters()
        self.addParameter(QgsProcessingParameterNumber(self.STEPS, "Generation steps T", defaultValue=12, minValue=1,
                                                       maxValue=100))
        self.addParameter(QgsProcessingParameterEnum(self.SCHEDULE, "Schedule", list(self.SCHEDULES), defaultValue=0))
        self.addParameter(QgsProcessingParameterNumber(self.SEED, "Random seed", defaultValue=0, minValue=0))
        method = QgsProcessingParameterEnum(self.METHOD, "Method (gmae: COHO; the others are baselines)",
                                            list(self.METHODS), defaultValue=0)
        method.setFlags(method.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(method)
        codes = QgsProcessingParameterEnum(
            self.CODES, "GMAE codes (pool: the most likely real code of the known blocks most similar in shape; "
                        "bins: drawn per dimension, as COHO; automatic: pool, or bins with a style city)",
            list(self.CODE_CHOICES), defaultValue=0)
        codes.setFlags(codes.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(codes)
        tidy = QgsProcessingParameterBoolean(
            self.TIDY, "Keep generated buildings inside their block (moved, or cut) and remove overlaps",
            defaultValue=True)
        tidy.setFlags(tidy.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(tidy)
        self.addParameter(QgsProcessingParameterFeatureSink(self.OUTPUT, "Buildings", QgsProcessing.TypeVectorPolygon))

    def code_source(self, parameters, context):
        """The engine's ``codes_from``: None (automatic) or one of ``CODE_SOURCES``."""
        choice = self.CODE_CHOICES[self.parameterAsEnum(parameters, self.CODES, context)]
        return None if choice == "automatic" else choice

    def models(self, parameters, context):
        from ..deps import MissingDependency, require
        try:
            require(["torch", "sklearn", "scipy"])
        except MissingDependency as err:
            raise QgsProcessingException(str(err)) from err
        from ..engine.errors import InputError
        from ..engine.train_bvae import load_model
        from ..engine.train_gmae import load_gmae
        from ..engine.resources import shipped_model
        bvae = self.parameterAsFile(parameters, self.BVAE_MODEL, context) or shipped_model("bvae.pt")
        gmae = self.parameterAsFile(parameters, self.GMAE_MODEL, context) or shipped_model("gmae.pt")
        try:
            return load_model(bvae), load_gmae(gmae)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err

    def run_layout(self, parameters, context, feedback, keep_existing: bool, prior_fraction, style=None,
                   style_strength: int = 0, models=None):
        """``models``: the (bvae, gmae) pair where the caller loaded it already."""
        from .. import qgis_io
        from ..engine.errors import InputError
        from ..engine.layout import complete_city
        bvae, gmae = models or self.models(parameters, context)
        made = city_inputs.city_graph(self, parameters, context, feedback, progress_end=40.0)
        if made is None:
            return {}
        graph, working, output_crs = made
        feedback.setProgressText("generating")
        try:
            layout = complete_city(graph, bvae, gmae, keep_existing=keep_existing, prior_fraction=prior_fraction,
                                   steps=self.parameterAsInt(parameters, self.STEPS, context),
                                   schedule=self.SCHEDULES[self.parameterAsEnum(parameters, self.SCHEDULE, context)],
                                   seed=self.parameterAsInt(parameters, self.SEED, context), style=style,
                                   style_strength=style_strength if style is not None else 0,
                                   method=self.METHODS[self.parameterAsEnum(parameters, self.METHOD, context)],
                                   tidy=self.parameterAsBool(parameters, self.TIDY, context),
                                   codes_from=self.code_source(parameters, context))
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        if feedback.isCanceled():
            return {}
        feedback.setProgress(90.0)
        fields = qgis_io.qgs_fields(BUILDING_FIELDS)
        sink, dest = self.parameterAsSink(parameters, self.OUTPUT, context, fields, QgsWkbTypes.Polygon, output_crs)
        records = ((layout.footprints.wkb(i), [i, layout.block[i], layout.height[i], layout.source[i],
                                               layout.confidence[i], layout.step[i]]) for i in range(len(layout.footprints)))
        qgis_io.write_records(sink, fields, records, qgis_io.transform(working, output_crs), feedback)
        feedback.pushInfo(f"{len(layout.generated_blocks)} blocks generated, {len(layout.footprints)} buildings")
        self._buildings_dest = dest
        return {self.OUTPUT: dest}

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        from ..styles import attach_building_style
        attach_building_style(self, context, getattr(self, "_buildings_dest", None))
        return {}
