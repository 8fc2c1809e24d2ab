"""The COHO dock: pick layers and parameters, run a COHO Processing algorithm as a background task.

The dock runs exactly the Processing algorithms (``coho:*``) through ``QgsProcessingAlgRunnerTask``, so QGIS
stays responsive; progress and messages come through the task's feedback, Cancel cancels it, and the result
layers are added to the project (buildings styled by height) when the task has finished, on the main thread.

Each control stands for a parameter of the algorithms (``PARAMETER_ROWS``) and is shown for the tools that
have that parameter; the outputs are Processing's own destination widgets (a temporary layer, a file, a
GeoPackage table), one per output of the chosen tool.

A run keeps what it was started with (``Run``: the tool, its parameters and outputs, the algorithm, context
and feedback), so changing the dock's controls while it runs changes nothing about it, and the objects the
task points to live until the next run starts (after the task manager has deleted the finished task).
The algorithms import torch on this (the main) thread when the task is made (``prepareAlgorithm``): see
``coho_qgis.threads`` for the crash that prevents.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from qgis.core import (QgsApplication, QgsMapLayerProxyModel, QgsProcessingAlgorithm, QgsProcessingAlgRunnerTask,
                       QgsProcessingContext, QgsProcessingFeatureSourceDefinition, QgsProcessingFeedback, QgsProject,
                       QgsVectorLayer, QgsWkbTypes)
from qgis.gui import QgsFileWidget, QgsMapLayerComboBox, QgsProcessingLayerOutputDestinationWidget
from qgis.PyQt.QtCore import Qt, pyqtSignal
from qgis.PyQt.QtGui import QIcon
from qgis.PyQt.QtWidgets import (QCheckBox, QComboBox, QDockWidget, QDoubleSpinBox, QFormLayout, QHBoxLayout, QLabel,
                                 QLineEdit, QPlainTextEdit, QProgressBar, QPushButton, QScrollArea, QSpinBox,
                                 QVBoxLayout, QWidget)

from ..engine.generation.options import TYPICAL_HEIGHT_RANGE
from ..processing.city_inputs import CANCELLED, OSM_LAYERS, POLICY_LABELS
from ..styles import style_buildings

#: the tools the dock offers: algorithm id -> (label, output parameters to load)
TOOLS: Dict[str, tuple] = {
    "coho:completelayout": ("Complete layout", ("OUTPUT",)),
    "coho:generatelayout": ("Generate layout", ("OUTPUT",)),
    "coho:fillmissingheights": ("Fill missing heights", ("OUTPUT",)),
    "coho:buildcitygraph": ("Build city graph", ("OUTPUT_BLOCKS", "OUTPUT_BUILDINGS", "OUTPUT_EDGES", "OUTPUT_GRAPH")),
    "coho:regeneratearea": ("Regenerate area", ("OUTPUT_VARIANTS",)),
}
#: outputs that are a file of layout variants: each variant's buildings layer is added
VARIANT_OUTPUTS = ("OUTPUT_VARIANTS",)
#: outputs that are files, not layers (listed in the log, not added to the project)
FILE_OUTPUTS = ("OUTPUT_GRAPH",)
#: outputs a run writes unless the user skips them (the others start skipped)
MADE_BY_DEFAULT = ("OUTPUT", "OUTPUT_BLOCKS", "OUTPUT_BUILDINGS", "OUTPUT_EDGES", "OUTPUT_VARIANTS")
#: the layer name each output gets in the project; a name the project holds already gets " (2)", " (3)", ...
LAYER_NAMES = {"coho:fillmissingheights": {"OUTPUT": "buildings with heights"},
               "coho:completelayout": {"OUTPUT": "completed layout"},
               "coho:generatelayout": {"OUTPUT": "generated layout"}}
#: what each tool does, for the dock's help line
TOOL_HELP = {
    "coho:completelayout": "Keeps every existing building and generates the blocks that have none.",
    "coho:generatelayout": ("Generates every block from the roads; a prior fraction keeps that share of the blocks "
                            "with seed buildings; a style city steers the layout towards its style."),
    "coho:fillmissingheights": ("A copy of the buildings with all their fields and every height filled "
                                "(height_src: tagged, levels, predicted, nearby median, city median or block VAE)."),
    "coho:buildcitygraph": ("Blocks, buildings with blocks, block edges; its 'City graph file' is a style city "
                            "for Generate."),
    "coho:regeneratearea": ("Redesigns the blocks inside the area (or the blocks you selected in a blocks layer) in "
                            "variants, every other building kept; each variant is added as a layer."),
}
#: the fields of a layout, explained (docs/outputs.md)
FIELDS_HELP = ("Layout fields: height (m) and height_src (how it was known or made), source (prior: kept in its "
               "block; unassigned: kept, in no block; generated), confidence: a probability from 0 to 1, the "
               "GMAE's probability of the layout code its block received (guessing gives about 0.05); kept "
               "buildings have 1. step: the generation step of its block (0: kept).")
#: names that say a polygon layer holds buildings (the Buildings box takes such a layer when it is added)
BUILDING_NAMES = ("multipolygons", "building", "footprint", "bldg")
#: the style city's sources in the dock
STYLE_MODES = ("none", "file", "layers")


class _Feedback(QgsProcessingFeedback):
    """Processing feedback that also forwards messages and step texts as Qt signals (called on the task's
    thread; queued to the dock's widgets on the main thread)."""

    message = pyqtSignal(str)
    stage = pyqtSignal(str)

    def pushInfo(self, info):  # noqa: N802
        super().pushInfo(info)
        self.message.emit(info)

    def pushWarning(self, warning):  # noqa: N802
        super().pushWarning(warning)
        self.message.emit(f"Warning: {warning}")

    def reportError(self, error, fatalError=False):  # noqa: N802,N803
        super().reportError(error, fatalError)
        if error != CANCELLED:               # a cancelled run says so itself (``CohoDock.finished``)
            self.message.emit(f"Error: {error}")

    def setProgressText(self, text):  # noqa: N802
        super().setProgressText(text)
        self.stage.emit(text)


@dataclass
class Run:
    """One run of a tool, as it was started: what ``finished`` needs, whatever the controls say by then."""

    tool: str
    label: str
    outputs: Tuple[str, ...]
    parameters: Dict
    algorithm: QgsProcessingAlgorithm
    context: QgsProcessingContext
    feedback: _Feedback
    task: Optional[QgsProcessingAlgRunnerTask] = None
    started: float = field(default_factory=time.monotonic)
    cancelled_at: Optional[float] = None
    ended: Optional[float] = None


def looks_like_buildings(layer) -> bool:
    """A polygon layer whose name or source names buildings (an OSM file's 'multipolygons', 'buildings')."""
    if not isinstance(layer, QgsVectorLayer) or layer.geometryType() != QgsWkbTypes.PolygonGeometry:
        return False
    if layer.customProperty("coho/result"):
        return False
    text = f"{layer.name()} {layer.source().split('|', 1)[-1]}".lower()
    return any(name in text for name in BUILDING_NAMES)


class CohoDock(QDockWidget):
    def __init__(self, parent: Optional[QWidget] = None) -> None:
        super().__init__("COHO city layouts", parent)
        self.setObjectName("CohoDock")
        from ..processing.provider import ICON
        if os.path.exists(ICON):
            self.setWindowIcon(QIcon(ICON))
        self.definitions: Dict[str, Optional[QgsProcessingAlgorithm]] = {
            tool: QgsApplication.processingRegistry().createAlgorithmById(tool) for tool in TOOLS}
        body = QWidget(self)
        self.help = QLabel(body)
        self.help.setWordWrap(True)
        self.help.setTextFormat(Qt.PlainText)
        form_widget = QWidget()
        form = QFormLayout(form_widget)
        self.rows: List[Tuple[str, QWidget]] = []      # (parameter, widget): shown where the tool has it
        self.tool = QComboBox(body)
        for algorithm_id, (label, _) in TOOLS.items():
            self.tool.addItem(label, algorithm_id)
        form.addRow("Tool", self.tool)
        self.roads = self._layer_box(QgsMapLayerProxyModel.LineLayer, empty=False)
        self.roads.setToolTip("Road centrelines; from an OSM file its 'lines' layer")
        self.buildings = self._layer_box(QgsMapLayerProxyModel.PolygonLayer)
        self.buildings.setToolTip("Building footprints; from an OSM file its 'multipolygons' layer")
        self.blocks = self._layer_box(QgsMapLayerProxyModel.PolygonLayer)
        self.blocks.setToolTip("Block polygons instead of blocks from the roads (e.g. census blocks)")
        from ..engine.graph.assign import KNOWN_POLICIES
        from ..engine.graph.blocks import BlockOptions
        from ..engine.reading.osm_tags import DEFAULT_ROAD_CLASSES
        defaults = BlockOptions()
        self.road_classes = QLineEdit(",".join(DEFAULT_ROAD_CLASSES), body)
        self.min_area = self._area_box(defaults.min_area_m2)
        self.max_area = self._area_box(defaults.max_area_m2)
        self.empty_blocks = QComboBox(body)
        for policy in KNOWN_POLICIES:
            self.empty_blocks.addItem(POLICY_LABELS.get(policy, policy), policy)
        self.prior_fraction = QDoubleSpinBox(body)
        self.prior_fraction.setRange(0.0, 1.0)
        self.prior_fraction.setSingleStep(0.1)
        self.prior_fraction.setDecimals(2)
        self.prior_fraction.setToolTip("Generate: the share of the blocks with seed buildings that keep them")
        self.fill_open_space = QCheckBox("Fill open space too (parks, water, cemeteries, pitches)", body)
        self.fill_heights = QCheckBox("Predict missing heights of kept buildings", body)
        self.fill_heights.setChecked(True)
        self.calibrate_heights = QCheckBox("Set generated heights from the known heights around them", body)
        self.calibrate_heights.setChecked(True)
        low, high = TYPICAL_HEIGHT_RANGE
        self.typical_height = QDoubleSpinBox(body)     # its minimum, shown as the special text, means none
        self.typical_height.setRange(low - 0.1, high)
        self.typical_height.setDecimals(1)
        self.typical_height.setSuffix(" m")
        self.typical_height.setSpecialValueText("from the models and the known heights")
        self.typical_height.setToolTip(f"The median of the generated buildings' heights, {low:g} to {high:g} m "
                                       "(about 3 m a storey), whatever the city knows (docs/heights.md)")
        self.typical_height.valueChanged.connect(
            lambda _: self.calibrate_heights.setEnabled(self.chosen_typical_height() == 0.0))
        self.adapt = QCheckBox("Adapt the GMAE to this city first", body)
        self.adapt.setToolTip("Complete: fine-tune the GMAE on this city's known blocks before generating "
                              "(about a minute for 1,000 blocks; docs/adapt.md)")
        self.calibrate_heights.setToolTip("Where at least 30 kept buildings have a real height (tagged or levels); "
                                          "off: the block VAE's heights as decoded")
        self.area = self._layer_box(QgsMapLayerProxyModel.PolygonLayer)
        self.area.setToolTip("The area to regenerate: polygons, or a blocks layer (Build city graph) with blocks "
                             "selected on the map")
        self.area_selected = QCheckBox("Only its selected features", body)
        self.area_selected.setChecked(True)
        self.fill_empty = QCheckBox("Fill empty blocks of the area too", body)
        self.variants = QSpinBox(body)
        self.variants.setRange(1, 50)
        self.variants.setValue(3)
        self.style_mode = QComboBox(body)
        for mode, label in zip(STYLE_MODES, ("none", "from a file made by Build city graph", "from layers")):
            self.style_mode.addItem(label, mode)
        self.style_file = QgsFileWidget(body)
        self.style_file.setFilter("COHO city graph (*.gpkg)")
        self.style_file.lineEdit().setPlaceholderText("Build city graph's City graph file")
        self.style_roads = self._layer_box(QgsMapLayerProxyModel.LineLayer)
        self.style_buildings = self._layer_box(QgsMapLayerProxyModel.PolygonLayer)
        self.style_strength = QSpinBox(body)
        self.style_strength.setRange(0, 32)
        self.style_strength.setValue(4)
        self.steps = QSpinBox(body)
        self.steps.setRange(1, 100)
        self.steps.setValue(12)
        self.schedule = QComboBox(body)
        self.schedule.addItems(["cosine", "linear", "log"])
        self.seed = QSpinBox(body)
        self.seed.setRange(0, 2 ** 31 - 1)
        self.bvae_model = QgsFileWidget(body)
        self.bvae_model.setFilter("COHO block VAE model (*.pt)")
        self.bvae_model.lineEdit().setPlaceholderText("the shipped model")
        self.model = QgsFileWidget(body)
        self.model.setFilter("COHO GMAE model (*.pt)")
        self.model.lineEdit().setPlaceholderText("the shipped model")
        for label, widget, parameter in (
                ("Roads", self.roads, "ROADS"), ("Buildings", self.buildings, "BUILDINGS"),
                ("Blocks", self.blocks, "BLOCKS"), ("Road classes", self.road_classes, "ROAD_CLASSES"),
                ("Smallest block (m2)", self.min_area, "MIN_AREA"), ("Largest block (m2)", self.max_area, "MAX_AREA"),
                ("Empty blocks are", self.empty_blocks, "EMPTY_BLOCKS"),
                ("Prior fraction", self.prior_fraction, "PRIOR_FRACTION"),
                ("", self.fill_open_space, "FILL_OPEN_SPACE"), ("", self.fill_heights, "FILL_HEIGHTS"),
                ("", self.calibrate_heights, "CALIBRATE_HEIGHTS"),
                ("Typical height", self.typical_height, "TYPICAL_HEIGHT"), ("", self.adapt, "ADAPT"),
                ("Area", self.area, "AREA"), ("", self.area_selected, "AREA"), ("", self.fill_empty, "FILL_EMPTY"),
                ("Variants", self.variants, "VARIANTS"),
                ("Style city", self.style_mode, "STYLE_CITY"), ("Style city file", self.style_file, "STYLE_CITY"),
                ("Style city roads", self.style_roads, "STYLE_ROADS"),
                ("Style city buildings", self.style_buildings, "STYLE_BUILDINGS"),
                ("Style strength", self.style_strength, "STYLE_STRENGTH"),
                ("Steps T", self.steps, "STEPS"), ("Schedule", self.schedule, "SCHEDULE"), ("Seed", self.seed, "SEED"),
                ("Block VAE model", self.bvae_model, "BVAE_MODEL"), ("GMAE model", self.model, "GMAE_MODEL")):
            form.addRow(label, widget)
            self.rows.append((parameter, widget))
        self.outputs_form = QFormLayout()
        form.addRow(self.outputs_form)
        self.output_widgets: Dict[str, QgsProcessingLayerOutputDestinationWidget] = {}
        self.form = form
        scroll = QScrollArea(body)
        scroll.setWidgetResizable(True)
        scroll.setWidget(form_widget)
        self.run_button = QPushButton("Run", body)
        self.cancel_button = QPushButton("Cancel", body)
        self.cancel_button.setEnabled(False)
        buttons = QHBoxLayout()
        buttons.addWidget(self.run_button)
        buttons.addWidget(self.cancel_button)
        self.progress = QProgressBar(body)
        self.progress.setRange(0, 100)
        self.log = QPlainTextEdit(body)
        self.log.setReadOnly(True)
        layout = QVBoxLayout(body)
        layout.addWidget(self.help)
        layout.addWidget(scroll, 3)
        layout.addLayout(buttons)
        layout.addWidget(self.progress)
        layout.addWidget(self.log, 1)
        self.setWidget(body)
        self.run_button.clicked.connect(self.run)
        self.cancel_button.clicked.connect(self.cancel)
        self.tool.currentIndexChanged.connect(self.tool_changed)
        self.style_mode.currentIndexChanged.connect(self.show_rows)
        QgsProject.instance().layersAdded.connect(self.layers_added)
        self.task: Optional[QgsProcessingAlgRunnerTask] = None   # the running task, None between runs
        self.current: Optional[Run] = None                        # the run in progress
        self.last: Optional[Run] = None   # the last finished run: its objects outlive its task
        self.layers_added(list(QgsProject.instance().mapLayers().values()))
        self.tool_changed()

    def detach(self) -> None:
        """Stop following the project (the plugin's unload, before the dock is deleted)."""
        try:
            QgsProject.instance().layersAdded.disconnect(self.layers_added)
        except TypeError:                     # not connected
            pass

    def _layer_box(self, filters, empty: bool = True) -> QgsMapLayerComboBox:
        box = QgsMapLayerComboBox(self)
        box.setFilters(filters)
        if empty:
            box.setAllowEmptyLayer(True)
            box.setLayer(None)
        return box

    def _area_box(self, value: float) -> QDoubleSpinBox:
        box = QDoubleSpinBox(self)
        box.setRange(0.0, 1e9)
        box.setDecimals(0)
        box.setSingleStep(100.0)
        box.setValue(value)
        return box

    # ------------------------------------------------------------------------------------------- controls

    def algorithm_of(self, tool: Optional[str] = None) -> Optional[QgsProcessingAlgorithm]:
        return self.definitions.get(tool or self.tool.currentData())

    def has_parameter(self, name: str, tool: Optional[str] = None) -> bool:
        algorithm = self.algorithm_of(tool)
        return algorithm is None or algorithm.parameterDefinition(name) is not None

    def tool_changed(self, *args) -> None:
        """Show the chosen tool's controls and its output widgets."""
        tool = self.tool.currentData()
        self.help.setText(f"{TOOL_HELP.get(tool, '')}\n{OSM_LAYERS}\n{FIELDS_HELP}")
        while self.outputs_form.rowCount():
            self.outputs_form.removeRow(0)             # deletes the row's widgets
        self.output_widgets = {}
        algorithm = self.algorithm_of(tool)
        for output in TOOLS[tool][1]:
            definition = algorithm.parameterDefinition(output) if algorithm is not None else None
            if definition is None:
                continue
            widget = QgsProcessingLayerOutputDestinationWidget(definition, output in MADE_BY_DEFAULT, self)
            self.output_widgets[output] = widget
            self.outputs_form.addRow(definition.description(), widget)
        self.show_rows()

    def show_rows(self, *args) -> None:
        mode = self.style_mode.currentData()
        for parameter, widget in self.rows:
            visible = self.has_parameter(parameter)
            if widget is self.style_file:
                visible = visible and mode == "file"
            elif widget in (self.style_roads, self.style_buildings):
                visible = visible and mode == "layers"
            elif widget is self.style_strength:
                visible = visible and mode != "none"
            widget.setVisible(visible)
            label = self.form.labelForField(widget)
            if label is not None:
                label.setVisible(visible)

    def layers_added(self, layers) -> None:
        """Fill the empty Buildings box with a polygon layer that holds buildings (an OSM 'multipolygons')."""
        if self.buildings.currentLayer() is not None:
            return
        for layer in layers:
            if looks_like_buildings(layer):
                self.buildings.setLayer(layer)
                return

    def chosen_typical_height(self) -> float:
        """The Typical height box's value, 0 where it shows "from the models" (its minimum)."""
        box = self.typical_height
        return 0.0 if box.value() <= box.minimum() else box.value()

    def parameters(self, algorithm=None) -> Dict:
        """The chosen tool's parameters; the options only where ``algorithm`` (if given) has them."""
        params = {"ROADS": self.roads.currentLayer(), "ROAD_CLASSES": self.road_classes.text(),
                  "MIN_AREA": self.min_area.value(), "MAX_AREA": self.max_area.value(),
                  "EMPTY_BLOCKS": self.empty_blocks.currentIndex(), "PRIOR_FRACTION": self.prior_fraction.value(),
                  "FILL_OPEN_SPACE": self.fill_open_space.isChecked(), "FILL_HEIGHTS": self.fill_heights.isChecked(),
                  "CALIBRATE_HEIGHTS": self.calibrate_heights.isChecked(),
                  "TYPICAL_HEIGHT": self.chosen_typical_height(), "ADAPT": self.adapt.isChecked(),
                  "FILL_EMPTY": self.fill_empty.isChecked(), "VARIANTS": self.variants.value(),
                  "STEPS": self.steps.value(), "SCHEDULE": self.schedule.currentIndex(), "SEED": self.seed.value()}
        for key, widget in (("GMAE_MODEL", self.model), ("BVAE_MODEL", self.bvae_model)):
            if widget.filePath():
                params[key] = widget.filePath()
        for key, box in (("BUILDINGS", self.buildings), ("BLOCKS", self.blocks)):
            if box.currentLayer() is not None:
                params[key] = box.currentLayer()
        if self.area.currentLayer() is not None:
            params["AREA"] = QgsProcessingFeatureSourceDefinition(self.area.currentLayer().id(),
                                                                  self.area_selected.isChecked())
        mode = self.style_mode.currentData()
        if mode == "file" and self.style_file.filePath():
            params["STYLE_CITY"] = self.style_file.filePath()
        elif mode == "layers":
            for key, box in (("STYLE_ROADS", self.style_roads), ("STYLE_BUILDINGS", self.style_buildings)):
                if box.currentLayer() is not None:
                    params[key] = box.currentLayer()
        if mode != "none":
            params["STYLE_STRENGTH"] = self.style_strength.value()
        for output in TOOLS[self.tool.currentData()][1]:
            widget = self.output_widgets.get(output)
            if widget is None:
                if output not in FILE_OUTPUTS:
                    params[output] = "TEMPORARY_OUTPUT"
            elif not widget.outputIsSkipped():
                value = widget.value()
                if value not in (None, ""):
                    params[output] = value
                elif output not in FILE_OUTPUTS:        # a file destination left empty: a temporary file
                    params[output] = "TEMPORARY_OUTPUT"
        if algorithm is not None:
            params = {k: v for k, v in params.items() if algorithm.parameterDefinition(k) is not None}
        return params

    # ------------------------------------------------------------------------------------------------ runs

    def run(self) -> Optional[QgsProcessingAlgRunnerTask]:
        """Start the chosen tool as a background task (returns it; None if it could not start)."""
        if self.current is not None:
            self.log.appendPlainText("A run is in progress: wait for it or cancel it.")
            return None
        tool = self.tool.currentData()
        if self.roads.currentLayer() is None and (self.blocks.currentLayer() is None or
                                                  not self.has_parameter("BLOCKS", tool)):
            self.log.appendPlainText("Choose a roads layer first (from an OSM file: its 'lines' layer).")
            return None
        algorithm = QgsApplication.processingRegistry().createAlgorithmById(tool)
        if algorithm is None:
            self.log.appendPlainText("The COHO Processing provider is not loaded.")
            return None
        context = QgsProcessingContext()
        context.setProject(QgsProject.instance())
        parameters = self.parameters(algorithm)
        ok, message = algorithm.checkParameterValues(parameters, context)
        if not ok:
            self.log.appendPlainText(f"Not started: {message}")
            return None
        label = self.tool.currentText()
        outputs = tuple(o for o in TOOLS[tool][1] if o in parameters)
        run = Run(tool, label, outputs, parameters, algorithm, context, _Feedback())
        run.feedback.progressChanged.connect(lambda value, run=run: self._progress(run, value))
        run.feedback.stage.connect(lambda text, run=run: self._stage(run, text))
        run.feedback.message.connect(self.log.appendPlainText)
        self.last = None                     # the previous run's task is gone by now
        self.log.appendPlainText(f"Running {label} ...")
        # the task prepares the algorithm here, on the main thread: the output check, torch's import
        task = QgsProcessingAlgRunnerTask(algorithm, parameters, context, run.feedback)
        if run.feedback.isCanceled():        # prepareAlgorithm refused: the task cancelled itself (its
            # error is in the log already) and would never report back
            self.log.appendPlainText(f"{label} did not start; nothing was added.")
            return None
        run.task = task
        task.executed.connect(lambda ok, results, run=run: self.finished(run, ok, results))
        self.current, self.task = run, task
        self.progress.setValue(0)
        self.progress.setFormat("%p%")
        self.run_button.setEnabled(False)
        self.cancel_button.setEnabled(True)
        QgsApplication.taskManager().addTask(task)
        return task

    def _progress(self, run: Run, value: float) -> None:
        if run is self.current:
            self.progress.setValue(int(value))

    def _stage(self, run: Run, text: str) -> None:
        if run is self.current:
            self.progress.setFormat(f"%p%  {text}")

    def cancel(self) -> None:
        """Cancel the running task: it stops at its next progress report (at most about a second)."""
        run = self.current
        if run is None or run.cancelled_at is not None:
            return
        run.cancelled_at = time.monotonic()
        self.cancel_button.setEnabled(False)
        self.log.appendPlainText(f"Cancelling {run.label} ...")
        run.task.cancel()                    # QgsProcessingAlgRunnerTask.cancel cancels the feedback too

    def result_layer(self, run: Run, output: str, value: str):
        """The layer of an output: the run's temporary layer, or the written file opened (its .qml style
        with it)."""
        layer = run.context.takeResultLayer(value)
        if layer is None and isinstance(value, str) and value:
            layer = QgsVectorLayer(value, output, "ogr")
            if not layer.isValid():
                return None
        return layer

    def finished(self, run: Run, ok: bool, results: Dict) -> None:
        """Add the run's result layers to the project (main thread) and re-enable the dock."""
        run.ended = time.monotonic()
        if run is self.current:
            self.current, self.task = None, None
        self.last = run
        self.run_button.setEnabled(True)
        self.cancel_button.setEnabled(False)
        if not ok or not results:
            what = "cancelled" if run.cancelled_at is not None or run.feedback.isCanceled() else "failed"
            self.log.appendPlainText(f"{run.label} {what}; nothing was added.")
            self.progress.setFormat("%p%")
            return
        for output in run.outputs:
            value = results.get(output)
            if value is None:
                continue
            if output in FILE_OUTPUTS:
                self.log.appendPlainText(f"Wrote {value}")
                continue
            if output in VARIANT_OUTPUTS:
                self.add_variants(value)
                continue
            layer = self.result_layer(run, output, value)
            if layer is None:
                continue
            layer.setName(unique_layer_name(LAYER_NAMES.get(run.tool, {}).get(output) or (
                "layout" if output == "OUTPUT" else output.replace("OUTPUT_", "").lower())))
            layer.setCustomProperty("coho/result", True)      # never taken for the Buildings box
            style_buildings(layer)
            QgsProject.instance().addMapLayer(layer)
            where = f" ({value.split('|', 1)[0]})" if _is_file(value) else ""
            self.log.appendPlainText(f"Added {layer.name()}: {layer.featureCount()} features{where}")
        self.progress.setValue(100)
        self.progress.setFormat("%p%")

    def add_variants(self, path: str) -> None:
        """Add each layout variant of the file ``path`` (layers buildings, buildings_2, ...) styled by height."""
        from osgeo import ogr
        from ..engine.evaluation.evaluate import layout_variants
        from ..engine.generation.schema import variant_layers
        data = ogr.Open(path)
        count = 0 if data is None else layout_variants(data)
        data = None                                      # closed before QGIS opens its layers
        for k in range(1, count + 1):
            layer = QgsVectorLayer(f"{path}|layername={variant_layers(k)[0]}", unique_layer_name(f"variant {k}"),
                                   "ogr")
            layer.setCustomProperty("coho/result", True)
            style_buildings(layer)
            QgsProject.instance().addMapLayer(layer)
            self.log.appendPlainText(f"Added {layer.name()}: {layer.featureCount()} features ({path})")


def unique_layer_name(name: str) -> str:
    """``name``, or where the project has a layer of that name already, ``name (2)``, ``name (3)``, ...: each
    run's result can be told apart in the Layers panel."""
    taken = {layer.name() for layer in QgsProject.instance().mapLayers().values()}
    k = 2
    candidate = name
    while candidate in taken:
        candidate, k = f"{name} ({k})", k + 1
    return candidate


def _is_file(value) -> bool:
    return isinstance(value, str) and os.path.isfile(value.split("|", 1)[0])
