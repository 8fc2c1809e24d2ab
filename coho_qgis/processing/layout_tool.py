"""What *Complete layout*, *Generate layout* and *Regenerate area* share: models, schedule, block options, the
run's ``engine.generation.options.GenerationOptions`` built from the parameters (``LayoutTool.generation_options``, the
Processing tools' one binding), ``engine.generation.layout_run.run_layouts`` run on them, and the buildings output.

The buildings output is the command line's: the fields of ``engine.generation.layout_file.building_fields`` (those of
``engine.generation.schema.BUILDING_FIELDS``, their text fields ``engine.generation.schema.STRING_WIDTH`` wide, so a Shapefile keeps
them; then any input attributes the city graph's buildings carry, at the format's default width, so that no
kept building's long value is refused), written row by row from
``engine.generation.layout_file.building_rows``, with the kept buildings' missing heights predicted by
``engine.generation.layout.fill_kept_heights`` (docs/outputs.md).
"""

from __future__ import annotations

from collections import Counter

from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingParameterBoolean,
                       QgsProcessingParameterDefinition, QgsProcessingParameterEnum, QgsProcessingParameterFeatureSink,
                       QgsProcessingParameterFile, QgsProcessingParameterNumber, QgsWkbTypes)

from . import city_inputs
from .base import CohoAlgorithm
from ..engine.generation.options import (CODE_SOURCES, METHODS, SCHEDULES, TYPICAL_HEIGHT_RANGE,
                                         GenerationOptions as Defaults)
from ..threads import HEIGHT_MODULES, LAYOUT_MODULES

#: what the help texts say about the output's fields (docs/outputs.md has the whole table)
OUTPUT_HELP = ("Output (in the CRS of the roads or blocks layer): bldg_id, block_id, height (m), height_src (tagged, "
               "levels, predicted, nearby median, city median, block VAE, default; generated buildings: calibrated, from the known "
               "heights around them, typical height, around the typical height given, or generated, the block "
               "VAE's), source (prior: an input building kept in its "
               "block; unassigned: an input building in no block, kept; generated), source_id (a kept building's id "
               "in the input), confidence and step. confidence is a probability from 0 to 1: the GMAE's probability "
               "of the layout code its block received (the geometric mean over the code's dimensions; guessing "
               "gives 0.05); 1 for kept buildings; empty for the copy and random baselines. step: the generation "
               "step that accepted the block (0: kept).")


class ModelTool(CohoAlgorithm):
    """An algorithm that runs the models: their file parameters (the shipped ones by default), read as inputs."""

    BVAE_MODEL, GMAE_MODEL = "BVAE_MODEL", "GMAE_MODEL"
    NATIVE_MODULES = LAYOUT_MODULES

    def add_model_parameters(self) -> None:
        self.addParameter(QgsProcessingParameterFile(
            self.BVAE_MODEL, "Block VAE model (empty: the shipped one)", extension="pt", optional=True))
        self.addParameter(QgsProcessingParameterFile(
            self.GMAE_MODEL, "GMAE model, trained on that block VAE's codes (empty: the shipped one)", extension="pt",
            optional=True))

    def extra_inputs(self, parameters, context):
        """The shipped models are inputs too where no model file is given."""
        from ..engine.common.resources import shipped_model
        return tuple((f"{label} (shipped)", shipped_model(name)) for key, name, label in (
            (self.BVAE_MODEL, "bvae.pt", "Block VAE model"), (self.GMAE_MODEL, "gmae.pt", "GMAE model"))
            if self.parameterDefinition(key) is not None and not self.parameterAsFile(parameters, key, context))

    def models(self, parameters, context, gmae_needed: bool = True):
        """(block VAE, GMAE) of the model parameters, the shipped ones by default; the GMAE only with the block
        VAE whose codes it was trained on (``engine.models.gmae_model.check_pair``, as the command line), None where
        not needed (the random baseline)."""
        self.load_native_modules()           # before the engine's imports (``threads``)
        from ..engine.common.errors import InputError
        from ..engine.models.bvae_model import load_model
        from ..engine.models.gmae_model import load_gmae
        from ..engine.common.resources import shipped_model
        bvae_path = self.parameterAsFile(parameters, self.BVAE_MODEL, context) or shipped_model("bvae.pt")
        gmae_path = self.parameterAsFile(parameters, self.GMAE_MODEL, context) or shipped_model("gmae.pt")
        try:
            bvae = load_model(bvae_path)
            return bvae, (load_gmae(gmae_path, bvae=bvae, bvae_path=bvae_path) if gmae_needed else None)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err


class LayoutTool(ModelTool):
    STEPS, SCHEDULE, SEED, OUTPUT = "STEPS", "SCHEDULE", "SEED", "OUTPUT"
    METHOD, TIDY, CODES = "METHOD", "TIDY", "CODES"
    FILL_HEIGHTS, FILL_OPEN_SPACE, CALIBRATE_HEIGHTS = "FILL_HEIGHTS", "FILL_OPEN_SPACE", "CALIBRATE_HEIGHTS"
    TYPICAL_HEIGHT = "TYPICAL_HEIGHT"
    ADAPT = "ADAPT"
    SCHEDULES, METHODS, CODE_SOURCES = SCHEDULES, METHODS, CODE_SOURCES     # engine.generation.options: no torch imported
    CODE_CHOICES = ("automatic",) + CODE_SOURCES             # automatic: pool, or bins with a style city
    #: the share of the progress bar reading and the city graph take, then generation (to 90), then writing
    GRAPH_END, GENERATION_END = 30.0, 90.0

    def group(self) -> str:
        return "Layouts"

    def groupId(self) -> str:  # noqa: N802
        return "layouts"

    def add_layout_parameters(self) -> None:
        self.add_model_parameters()
        self.addParameter(QgsProcessingParameterNumber(self.STEPS, "Generation steps T", defaultValue=Defaults.steps,
                                                       minValue=1, maxValue=100))
        self.addParameter(QgsProcessingParameterEnum(self.SCHEDULE, "Schedule", list(self.SCHEDULES),
                                                     defaultValue=self.SCHEDULES.index(Defaults.schedule)))
        self.addParameter(QgsProcessingParameterNumber(self.SEED, "Random seed", defaultValue=Defaults.seed,
                                                       minValue=0))
        self.addParameter(QgsProcessingParameterBoolean(
            self.FILL_OPEN_SPACE, "Fill open space too (blocks the data marks as parks, water, cemeteries, pitches)",
            defaultValue=Defaults.fill_open_space))
        self.addParameter(QgsProcessingParameterBoolean(
            self.FILL_HEIGHTS, "Predict missing heights of kept buildings", defaultValue=Defaults.fill_kept_heights))
        self.addParameter(QgsProcessingParameterBoolean(
            self.CALIBRATE_HEIGHTS, "Set generated heights from the known heights around them (where at least 30 "
            "kept buildings have a real height)", defaultValue=Defaults.calibrate_heights))
        self.addParameter(QgsProcessingParameterNumber(
            self.TYPICAL_HEIGHT, f"Typical height of the generated buildings, m ({TYPICAL_HEIGHT_RANGE[0]:g} to "
            f"{TYPICAL_HEIGHT_RANGE[1]:g}, about 3 m a storey: their median, whatever the city knows, in place of the "
            "setting above; 0: from the models and the known heights)",
            QgsProcessingParameterNumber.Double, defaultValue=0.0, minValue=0.0, maxValue=TYPICAL_HEIGHT_RANGE[1]))
        method = QgsProcessingParameterEnum(self.METHOD, "Method (gmae: COHO; the others are baselines)",
                                            list(self.METHODS), defaultValue=self.METHODS.index(Defaults.method))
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
            defaultValue=Defaults.tidy)
        tidy.setFlags(tidy.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
        self.addParameter(tidy)
        self.addParameter(QgsProcessingParameterFeatureSink(self.OUTPUT, "Buildings", QgsProcessing.TypeVectorPolygon))

    def code_source(self, parameters, context):
        """The engine's ``codes_from``: None (automatic) or one of ``CODE_SOURCES``."""
        choice = self.CODE_CHOICES[self.parameterAsEnum(parameters, self.CODES, context)]
        return None if choice == "automatic" else choice

    def method(self, parameters, context) -> str:
        return self.METHODS[self.parameterAsEnum(parameters, self.METHOD, context)] \
            if self.has(self.METHOD) else Defaults.method

    def has(self, name: str) -> bool:
        return self.parameterDefinition(name) is not None

    def generation_options(self, parameters, context, **fixed) -> Defaults:
        """The run's options from this tool's parameters (those it lacks keep their defaults) and ``fixed``
        (what the tool decides, e.g. ``keep_existing``): the Processing tools' one binding of them."""
        from ..engine.common.errors import InputError
        values = {"steps": self.parameterAsInt(parameters, self.STEPS, context),
                  "schedule": self.SCHEDULES[self.parameterAsEnum(parameters, self.SCHEDULE, context)],
                  "seed": self.parameterAsInt(parameters, self.SEED, context),
                  "method": self.method(parameters, context), "codes_from": self.code_source(parameters, context),
                  "tidy": self.parameterAsBool(parameters, self.TIDY, context),
                  "calibrate_heights": self.parameterAsBool(parameters, self.CALIBRATE_HEIGHTS, context),
                  "typical_height": self.parameterAsDouble(parameters, self.TYPICAL_HEIGHT, context) or None}
        for name, key in ((self.FILL_OPEN_SPACE, "fill_open_space"), (self.FILL_HEIGHTS, "fill_kept_heights"),
                          (self.ADAPT, "adapt")):
            if self.has(name):
                values[key] = self.parameterAsBool(parameters, name, context)
        values.update(fixed)
        try:
            return Defaults(**values)
        except InputError as err:
            raise QgsProcessingException(str(err)) from err

    def prepareAlgorithm(self, parameters, context, feedback):  # noqa: N802
        ok = super().prepareAlgorithm(parameters, context, feedback)
        if ok and self.has(self.FILL_HEIGHTS) and self.parameterAsBool(parameters, self.FILL_HEIGHTS, context):
            self.load_native_modules(HEIGHT_MODULES)
        return ok

    def layouts(self, parameters, context, feedback, options: Defaults, style=None, regenerate=None, models=None,
                progress_start: float = 0.0):
        """(the city graph, its working and output CRS, the ``engine.generation.layout_run.LayoutRun`` of ``options``):
        the shared part of the layout tools. ``models``: the (bvae, gmae) pair where the caller loaded it
        already; ``progress_start``: where the bar stands when the city graph is begun (after a style city);
        ``regenerate``: a callable (graph, working CRS) -> bool per block, the blocks of a redesign."""
        self.load_native_modules()           # before the engine's imports (``threads``)
        from ..engine.common.errors import InputError
        from ..engine.generation.layout_run import run_layouts
        from ..engine.common.progress import Cancelled
        bvae, gmae = models or self.models(parameters, context, gmae_needed=options.method != "random")
        graph, working, output_crs = city_inputs.city_graph(self, parameters, context, feedback,
                                                            progress_start=progress_start,
                                                            progress_end=self.GRAPH_END)
        area = None if regenerate is None else regenerate(graph, working)
        feedback.setProgressText("generating")
        try:
            run = run_layouts(graph, bvae, gmae, options, style=style, regenerate=area,
                              progress=city_inputs.engine_progress(feedback, self.GRAPH_END, self.GENERATION_END),
                              log=feedback.pushInfo)
        except Cancelled:
            raise city_inputs.cancelled() from None
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        if feedback.isCanceled():
            raise city_inputs.cancelled()
        return graph, working, output_crs, run, area

    def run_layout(self, parameters, context, feedback, options: Defaults, style=None, models=None,
                   progress_start: float = 0.0):
        """One layout of ``options`` written to the buildings output (``layouts`` has the arguments)."""
        from .. import qgis_io
        from ..engine.generation import schema
        from ..engine.generation.layout_file import building_fields, building_rows
        from ..styles import write_style_beside
        graph, working, output_crs, run, _ = self.layouts(parameters, context, feedback, options, style, None,
                                                          models, progress_start)
        layout = run.layouts[0]
        # schema.BUILDING_FIELDS (text STRING_WIDTH wide), then the input attributes the city graph's buildings
        # carry (engine.generation.layout) at the format's default width: an input value is any length (a name, a
        # website), and a sink rejects a feature whose text exceeds its field's width
        fields = qgis_io.qgs_fields(schema.BUILDING_FIELDS, schema.STRING_WIDTH)
        attributes = building_fields(graph)[len(schema.BUILDING_FIELDS):]
        renamed = qgis_io.shapefile_renames(self, parameters, self.OUTPUT, context, [name for name, _ in attributes],
                                            [name for name, _ in schema.BUILDING_FIELDS])
        for field in qgis_io.qgs_fields([(renamed.get(name, name), kind) for name, kind in attributes]):
            fields.append(field)
        with qgis_io.Outputs(self, parameters, context) as outputs:
            dest = outputs.write(self.OUTPUT, fields, QgsWkbTypes.Polygon, output_crs, building_rows(graph, layout),
                                 qgis_io.transform(working, output_crs), feedback,
                                 city_inputs.engine_progress(feedback, self.GENERATION_END, 100.0),
                                 len(layout.footprints))
        style_file = write_style_beside(dest, aliases={new: old for old, new in renamed.items()})
        if renamed:
            feedback.pushInfo(qgis_io.renames_line(renamed))
        for line in self.summary(graph, layout, run.filled, options.fill_open_space):
            feedback.pushInfo(line)
        if style_file:
            feedback.pushInfo(f"Style: {style_file} (the file opens coloured by height)")
        self._buildings_dest = dest
        return {self.OUTPUT: dest}

    @staticmethod
    def summary(graph, layout, filled, fill_open_space: bool):
        """The log's account of a layout: buildings kept (prior, unassigned), generated, heights predicted
        (``filled``: how many; None where the prediction was not asked for)."""
        import numpy as np
        from ..engine.generation.heights import DEFAULT_HEIGHT_M, FALLBACK_SOURCE
        from ..engine.graph.assign import open_space_blocks
        sources = Counter(layout.source)
        kept = sources["prior"] + sources["unassigned"]
        generated = set(int(b) for b, src in zip(layout.block, layout.source) if src == "generated")
        yield (f"Kept {kept} input buildings ({sources['prior']} prior, in their blocks; {sources['unassigned']} "
               f"unassigned, in no block); {sources['generated']} buildings generated in "
               f"{plural(len(generated), 'block')} ({plural(len(layout.generated_blocks) - len(generated), 'block')} "
               f"of those to generate left empty by the model); {len(layout.footprints)} buildings in all")
        from ..engine.generation.height_calibration import CALIBRATED, TYPICAL
        calibrated = sum(h == CALIBRATED for h in layout.height_source)
        if calibrated:
            yield (f"{plural(calibrated, 'generated building')}: heights set from the known heights around them "
                   "(height_src calibrated)")
        typical = sum(h == TYPICAL for h in layout.height_source)
        if typical:
            yield (f"{plural(typical, 'generated building')}: heights set around the typical height given "
                   "(height_src typical height)")
        how = Counter(h for h, o in zip(layout.height_source, layout.origin) if o >= 0)
        words = ", ".join(f"{word} {n}" for word, n in sorted(how.items()))
        if kept and filled is not None:
            yield f"{plural(filled, 'kept building')} without a height got one; kept buildings' heights by source: {words}"
            if filled and how[FALLBACK_SOURCE] == filled:
                yield ("No height is known in this city to predict from: the block VAE read each of them from its "
                       "footprint and block (rough: docs/heights.md, setting c)")
            elif filled and how["default"] == filled:
                yield (f"No height is known in this city to predict from: each of them got the default "
                       f"{DEFAULT_HEIGHT_M:g} m (the 3D view is flat there)")
        elif kept:
            yield (f"Missing heights of kept buildings not predicted ({how['missing']} without a height: height "
                   f"NULL, height_src missing); kept buildings' heights by source: {words}")
        if not fill_open_space:
            empty = int(np.count_nonzero(open_space_blocks(graph)))
            if empty:
                yield (f"{plural(empty, 'open-space block')} (parks, water, ...) left empty: 'Fill open space too' "
                       "fills them")

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        from ..styles import attach_building_style
        attach_building_style(self, context, getattr(self, "_buildings_dest", None))
        return {}


def plural(count: int, noun: str) -> str:
    """``1 block``, ``2 blocks``."""
    return f"{count} {noun}{'' if count == 1 else 's'}"
