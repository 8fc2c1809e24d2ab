"""What every COHO Processing algorithm does before any work: refuse outputs that would overwrite an input,
and import its native modules on the thread that prepares the run (``threads``).

An OUTPUT naming the GeoPackage (or shapefile, OSM file, model file ...) that holds one of the inputs
would be overwritten by QGIS's writer before a single feature is read: the input is gone. Every
destination parameter is compared with every input's file by file identity (``engine.common.files.same_file``)
in ``checkParameterValues`` (the Toolbox dialog, ``processing.run`` and ``qgis_process`` call it) and again
in ``prepareAlgorithm`` (every run, the dock's included, before ``processAlgorithm``).
"""

from __future__ import annotations

import os
from typing import Iterator, List, Optional, Tuple

from qgis.core import (QgsDataSourceUri, QgsMapLayer, QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingFeatureSourceDefinition, QgsProcessingOutputLayerDefinition, QgsProcessingUtils,
                       QgsProperty, QgsProviderRegistry)

#: destinations that are no file
NOT_FILES = ("", "TEMPORARY_OUTPUT", "memory:")
#: destination URI prefixes of file databases (``provider:uri``, as Processing writes them)
FILE_DATABASES = ("ogr:", "spatialite:")
#: parameter types that name an input by a layer or a file
LAYER_TYPES = ("source", "vector", "raster", "layer", "multilayer")
FILE_TYPES = ("file",)


def same_file(a: str, b: str) -> bool:
    from ..engine.common.files import same_file as by_identity       # device and inode; links followed
    return by_identity(a, b)


def _static(value, context) -> object:
    if isinstance(value, QgsProperty):
        if value.propertyType() == QgsProperty.StaticProperty:
            return value.staticValue()
        return value.valueAsString(context.expressionContext())
    return value


def layer_path(layer: QgsMapLayer) -> Optional[str]:
    """The file a layer reads (None for a database, a web service, a memory layer)."""
    parts = QgsProviderRegistry.instance().decodeUri(layer.providerType(), layer.source())
    path = parts.get("path") or ""
    return path if path and os.path.exists(path) else None


def uri_path(text: str) -> Optional[str]:
    """The file of a layer source or destination string: ``path|layername=...``, ``ogr:dbname='path' ...``."""
    text = text.strip()
    for prefix in FILE_DATABASES:
        if text.startswith(prefix):
            return QgsDataSourceUri(text[len(prefix):]).database() or None
    if "://" in text or text.split(":", 1)[0] in ("memory", "postgres", "postgresql", "mssql", "oracle", "wfs"):
        return None
    return QgsProviderRegistry.instance().decodeUri("ogr", text).get("path") or text.split("|", 1)[0] or None


def input_files(algorithm: QgsProcessingAlgorithm, parameters, context) -> Iterator[Tuple[str, str]]:
    """(description, file) of every input parameter given as a file or a file-based layer."""
    for definition in algorithm.parameterDefinitions():
        if definition.isDestination() or parameters.get(definition.name()) is None:
            continue
        kind, value = definition.type(), parameters[definition.name()]
        values = value if isinstance(value, (list, tuple)) else [value]
        for item in values:
            if isinstance(item, QgsProcessingFeatureSourceDefinition):
                item = item.source
            item = _static(item, context)
            path = None
            if isinstance(item, QgsMapLayer):
                path = layer_path(item)
            elif isinstance(item, str) and item and kind in LAYER_TYPES:
                layer = QgsProcessingUtils.mapLayerFromString(item, context, False)   # a project layer's id
                path = layer_path(layer) if layer is not None else uri_path(item)
            elif isinstance(item, str) and item and kind in FILE_TYPES:
                path = item
            if path:
                yield definition.description(), path


def destination_files(algorithm: QgsProcessingAlgorithm, parameters, context) -> List[Tuple[str, List[str], bool]]:
    """(description, candidate files, whether it names a table in the file) of every destination parameter
    that writes a file (``ogr:dbname=... table=...`` adds a layer to the file; a plain path replaces it)."""
    found = []
    for definition in algorithm.destinationParameterDefinitions():
        value = parameters.get(definition.name(), definition.defaultValue())
        if isinstance(value, QgsProcessingOutputLayerDefinition):
            value = value.sink
        value = _static(value, context)
        text = "" if value is None else str(value)
        if text.strip() in NOT_FILES or text.startswith("memory:"):
            continue
        path = uri_path(text)
        if not path:
            continue
        candidates = [path]
        if not os.path.splitext(path)[1]:        # no extension: QGIS writes its default format, .gpkg
            candidates.append(path + ".gpkg")
        found.append((definition.description(), candidates, text.startswith(FILE_DATABASES)))
    return found


def outputs_problem(algorithm: QgsProcessingAlgorithm, parameters, context,
                    extra_inputs: Tuple[Tuple[str, str], ...] = ()) -> Optional[str]:
    """Why the destinations cannot be written (an input's file, or two outputs in one file), or None."""
    inputs = list(input_files(algorithm, parameters, context)) + [i for i in extra_inputs if i[1]]
    outputs = destination_files(algorithm, parameters, context)
    for output, candidates, _ in outputs:
        for name, path in inputs:
            if any(same_file(c, path) for c in candidates):
                return (f"The output '{output}' ({candidates[0]}) is the file of the input '{name}' ({path}): "
                        "writing it would destroy that input. Choose another output file.")
    for k, (first, a, a_table) in enumerate(outputs):
        for second, b, b_table in outputs[k + 1:]:
            if not (a_table and b_table) and same_file(a[0], b[0]):
                return (f"The outputs '{first}' and '{second}' name the same file ({a[0]}): one would "
                        "overwrite the other. Give each its own file.")
    return None


class CohoAlgorithm(QgsProcessingAlgorithm):
    """A COHO algorithm: outputs checked against the inputs, native modules imported in ``prepareAlgorithm``."""

    #: modules imported on the preparing thread (``threads.load_native_modules``)
    NATIVE_MODULES: Tuple[str, ...] = ()

    def extra_inputs(self, parameters, context) -> Tuple[Tuple[str, str], ...]:
        """Files read beyond the parameters (e.g. the shipped models when no model is given)."""
        return ()

    def output_problem(self, parameters, context) -> Optional[str]:
        return outputs_problem(self, parameters, context, self.extra_inputs(parameters, context))

    def checkParameterValues(self, parameters, context):  # noqa: N802
        ok, message = super().checkParameterValues(parameters, context)
        if ok and self.parameterDefinition("BLOCKS") is not None and self.parameterDefinition("ROADS") is not None \
                and all(parameters.get(key) in (None, "") for key in ("ROADS", "BLOCKS")):
            return False, "Give a roads layer (ROADS) or a blocks layer instead (BLOCKS, e.g. census blocks)"
        if ok:
            problem = self.output_problem(parameters, context)
            if problem:
                return False, problem
        return ok, message

    def prepareAlgorithm(self, parameters, context, feedback):  # noqa: N802
        from ..interrupts import INTERRUPTED, interrupted
        if interrupted():
            raise QgsProcessingException(INTERRUPTED)
        problem = self.output_problem(parameters, context)
        if problem:
            raise QgsProcessingException(problem)
        self.load_native_modules()
        return True

    def load_native_modules(self, names: Optional[Tuple[str, ...]] = None) -> None:
        """Import ``names`` (default ``NATIVE_MODULES``) here (see ``threads``); a missing one is named with its
        Debian package."""
        names = self.NATIVE_MODULES if names is None else names
        if not names:
            return
        from .. import threads
        from ..deps import MissingDependency, require
        try:
            threads.load_native_modules(names)
        except ImportError as err:
            try:
                require([name.split(".")[0] for name in names])
            except MissingDependency as missing:
                raise QgsProcessingException(str(missing)) from missing
            raise QgsProcessingException(f"COHO could not import its modules: {err}") from err
