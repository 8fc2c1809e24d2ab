"""Processing algorithm *Fill missing heights*: the buildings layer as it is, every building with a height.

The buildings are read into the city graph of the roads (or of a blocks layer), whose heights
``engine.generation.heights.fill_missing_heights`` completes: a tagged height (``height`` / ``building:height``) is kept,
``building:levels`` gives levels x 3 m, every other one is predicted from its footprint and the city's known
heights (``predicted``; ``nearby median`` or ``city median`` where the regressor does not beat them on the
city's own known heights, or too few are known; in a city without any, the
shipped block VAE's reading, ``block VAE``, see ``engine.generation.decoded_heights``). The output is a
copy of the input's building features with all their fields, plus ``height`` (m) and ``height_src`` (how).
A feature whose geometry is several polygons takes the height of its largest part.
"""

from __future__ import annotations

from qgis.core import (QgsFeature, QgsFeatureSink, QgsField, QgsFields, QgsProcessing, QgsProcessingException,
                       QgsProcessingParameterDefinition, QgsProcessingParameterFeatureSink)
from qgis.PyQt.QtCore import QVariant

from . import city_inputs
from .base import CohoAlgorithm
from ..threads import HEIGHT_MODULES, LAYOUT_MODULES

HEIGHT, HEIGHT_SRC = "height", "height_src"
#: the suffix an input field named like an added one is kept under (``height`` -> ``height_in``)
KEPT_SUFFIX = "_in"
#: an input building whose geometry held no usable polygon: no height (``height_src``)
MISSING = "missing"


def output_fields(fields: QgsFields, string_width: int):
    """The input's fields with ``height`` (real) and ``height_src`` (text) added; an input field of either name
    is kept renamed (``KEPT_SUFFIX``, at most 10 characters). Returns (fields, {input name: output name})."""
    taken = {f.name().lower() for f in fields} | {HEIGHT, HEIGHT_SRC}
    out, renamed = QgsFields(), {}
    for field in fields:
        name = field.name()
        if name.lower() in (HEIGHT, HEIGHT_SRC):
            stem, k = name[:10 - len(KEPT_SUFFIX)], 1
            new = stem + KEPT_SUFFIX
            while new.lower() in taken:
                k += 1
                new = f"{stem[:10 - len(KEPT_SUFFIX) - len(str(k))]}{KEPT_SUFFIX}{k}"
            taken.add(new.lower())
            renamed[name] = new
            field = QgsField(field)
            field.setName(new)
        out.append(field)
    out.append(QgsField(HEIGHT, QVariant.Double, "", 0))
    out.append(QgsField(HEIGHT_SRC, QVariant.String, "", string_width))
    return out, renamed


def with_names(fields: QgsFields, names: dict) -> QgsFields:
    """``fields`` with those named in ``names`` ({old: new}) renamed."""
    out = QgsFields()
    for field in fields:
        if field.name() in names:
            field = QgsField(field)
            field.setName(names[field.name()])
        out.append(field)
    return out


class FillMissingHeights(CohoAlgorithm):
    OUTPUT = "OUTPUT"
    NATIVE_MODULES = ("scipy.spatial",) + HEIGHT_MODULES

    def name(self) -> str:
        return "fillmissingheights"

    def displayName(self) -> str:  # noqa: N802
        return "Fill missing heights"

    def group(self) -> str:
        return "City graph"

    def groupId(self) -> str:  # noqa: N802
        return "citygraph"

    def createInstance(self):  # noqa: N802
        return FillMissingHeights()

    def shortHelpString(self) -> str:  # noqa: N802
        return ("Gives every building a height: a copy of the buildings layer with all its fields, plus 'height' "
                "(m) and 'height_src', which says where each height comes from: tagged (the input's height or "
                "building:height), levels (building:levels x 3 m), predicted (a gradient-boosted regressor fitted on "
                "the city's buildings of known height, from the footprint, its block and the known heights around "
                "it, where it beats the medians on the city's own known heights), nearby median (the other known heights "
                "of its block, else of the adjacent blocks), city median (also a city with fewer than 30 known heights) or block VAE (a city without any: the shipped "
                "block VAE reads each height from the footprint and its block; rough, docs/heights.md). "
                "An input field already called height or height_src is kept as height_in / height_sr_in. The "
                "blocks come from the roads (or a blocks layer, e.g. census blocks); a building in no block is "
                "predicted from its footprint and its neighbours alone. A building of several polygons takes the "
                "height of its largest part. Accuracy: docs/heights.md of the plugin's repository.\n\n"
                f"{city_inputs.OSM_LAYERS}\n\nNeeds python3-xgboost.")

    def initAlgorithm(self, config=None) -> None:  # noqa: N802
        city_inputs.add_city_parameters(self, blocks=True)
        buildings = self.parameterDefinition(city_inputs.BUILDINGS)
        buildings.setFlags(buildings.flags() & ~QgsProcessingParameterDefinition.FlagOptional)
        self.addParameter(QgsProcessingParameterFeatureSink(self.OUTPUT, "Buildings with heights",
                                                            QgsProcessing.TypeVectorPolygon))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self.load_native_modules()           # before the engine's imports (``threads``)
        from collections import Counter
        from .. import qgis_io
        from ..engine.common.errors import InputError
        from ..engine.generation.heights import fill_missing_heights
        from ..engine.common.progress import Cancelled
        from ..engine.generation.schema import HEIGHT_SOURCES, STRING_WIDTH
        from ..styles import write_style_beside
        source = city_inputs.unchecked_source(self, parameters, city_inputs.BUILDINGS, context)
        if source is None:
            raise QgsProcessingException("Give the buildings layer")
        parts = {}
        graph, _, _ = city_inputs.city_graph(self, parameters, context, feedback, progress_end=40.0,
                                             feature_parts=parts)
        feedback.setProgressText("predicting missing heights")
        feedback.setProgress(45.0)
        try:
            heights, how = fill_missing_heights(graph, fallback=self.block_vae_reading(graph, feedback))
        except InputError as err:
            raise QgsProcessingException(str(err)) from err
        if feedback.isCanceled():
            raise city_inputs.cancelled()
        fields, renamed = output_fields(source.fields(), STRING_WIDTH)
        if renamed:
            feedback.pushInfo("Input fields kept under new names: " + ", ".join(f"{a} -> {b}" for a, b in renamed.items()))
        names = fields.names()[:-2]
        for_shapefile = qgis_io.shapefile_renames(self, parameters, self.OUTPUT, context, names, (HEIGHT, HEIGHT_SRC))
        if for_shapefile:
            fields = with_names(fields, for_shapefile)
            feedback.pushInfo(qgis_io.renames_line(for_shapefile))
        originals = {new: old for old, new in renamed.items()}
        aliases = {new: originals.get(old, old) for old, new in for_shapefile.items()}
        counts = Counter()

        def height_of(feature_id):
            """(height, height_src) of an input feature: its largest part's."""
            indices = list(parts.get(feature_id, ()))
            if not indices:
                return None, MISSING
            i = max(indices, key=lambda k: graph.buildings[k].area)
            return float(heights[i]), HEIGHT_SOURCES.get(how[i], how[i])

        sink, dest = self.parameterAsSink(parameters, self.OUTPUT, context, fields, source.wkbType(),
                                          source.sourceCrs())
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, self.OUTPUT))
        total = max(len(parts), 1)
        with qgis_io.Outputs(self, parameters, context) as outputs:
            outputs.destinations.append(dest)
            try:
                written = 0
                for feature in source.getFeatures():
                    if feature.id() not in parts:    # not read as a building (land use, no geometry)
                        continue
                    if feedback.isCanceled():
                        raise Cancelled()
                    if written % 500 == 0:
                        feedback.setProgress(50.0 + 50.0 * written / total)
                    written += 1
                    height, word = height_of(feature.id())
                    counts[word] += 1
                    out = QgsFeature(fields)
                    out.setGeometry(feature.geometry())
                    out.setAttributes(list(feature.attributes()) + [height, word])
                    sink.addFeature(out, QgsFeatureSink.FastInsert)
            finally:
                del sink
        style_file = write_style_beside(dest, aliases=aliases)
        feedback.pushInfo(f"{sum(counts.values())} buildings written; height_src: "
                          + ", ".join(f"{word} {n}" for word, n in sorted(counts.items())))
        if style_file:
            feedback.pushInfo(f"Style: {style_file} (the file opens coloured by height)")
        self._buildings_dest = dest
        return {self.OUTPUT: dest}

    def extra_inputs(self, parameters, context):
        """The shipped block VAE is read in a city without any known height: an input too."""
        from ..engine.common.resources import shipped_model
        return (("Block VAE model (shipped)", shipped_model("bvae.pt")),)

    def block_vae_reading(self, graph, feedback):
        """``fill_missing_heights``' fallback for a city without any known height: the shipped block VAE's
        reading (``engine.generation.decoded_heights``); None where some height is known (it is not needed then)."""
        import numpy as np
        if np.isfinite(np.asarray(graph.heights, dtype=float)).any():
            return None
        from functools import partial
        self.load_native_modules(LAYOUT_MODULES)        # torch, imported as threads explains
        from ..engine.generation.decoded_heights import decoded_heights
        from ..engine.common.errors import InputError
        from ..engine.common.resources import shipped_model
        from ..engine.models.bvae_model import load_model
        feedback.pushInfo("No height is known in this city: the shipped block VAE reads them from the footprints")
        try:
            return partial(decoded_heights, graph, load_model(shipped_model("bvae.pt")))
        except InputError as err:
            raise QgsProcessingException(str(err)) from err

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        from ..styles import attach_building_style
        attach_building_style(self, context, getattr(self, "_buildings_dest", None))
        return {}
