"""The COHO dock: pick layers and parameters, run a COHO Processing algorithm as a background task.

The dock runs exactly the Processing algorithms (``coho:*``) through ``QgsProcessingAlgRunnerTask``, so QGIS
stays responsive; progress and messages come through the task's feedback, Cancel cancels it, and the result
layers are added to the project (buildings styled by height) when the task has finished, on the main thread.
"""

from __future__ import annotations

from typing import Dict, Optional

from qgis.core import (QgsApplication, QgsMapLayerProxyModel, QgsProcessingAlgRunnerTask, QgsProcessingContext,
                       QgsProcessingFeedback, QgsProject)
from qgis.gui import QgsFileWidget, QgsMapLayerComboBox
from qgis.PyQt.QtCore import pyqtSignal
from qgis.PyQt.QtWidgets import (QComboBox, QDockWidget, QFormLayout, QHBoxLayout, QLineEdit, QPlainTextEdit,
                                 QProgressBar, QPushButton, QSpinBox, QVBoxLayout, QWidget)

from ..styles import style_buildings

#: the tools the dock offers: algorithm id -> (label, output parameters to load)
TOOLS: Dict[str, tuple] = {
    "coho:completelayout": ("Complete layout", ("OUTPUT",)),
    "coho:generatelayout": ("Generate layout", ("OUTPUT",)),
    "coho:buildcitygraph": ("Build city graph", ("OUTPUT_BLOCKS", "OUTPUT_BUILDINGS", "OUTPUT_EDGES")),
}


class _Feedback(QgsProcessingFeedback):
    """Processing feedback that also forwards messages as a Qt signal (the log lives on the main thread)."""

    message = pyqtSignal(str)

    def pushInfo(self, info):  # noqa: N802
        super().pushInfo(info)
        self.message.emit(info)

    def reportError(self, error, fatalError=False):  # noqa: N802,N803
        super().reportError(error, fatalError)
        self.message.emit(f"Error: {error}")


class CohoDock(QDockWidget):
    def __init__(self, parent: Optional[QWidget] = None) -> None:
        super().__init__("COHO city layouts", parent)
        self.setObjectName("CohoDock")
        body = QWidget(self)
        form = QFormLayout()
        self.tool = QComboBox(body)
        for algorithm_id, (label, _) in TOOLS.items():
            self.tool.addItem(label, algorithm_id)
        self.roads = QgsMapLayerComboBox(body)
        self.roads.setFilters(QgsMapLayerProxyModel.LineLayer)
        self.buildings = QgsMapLayerComboBox(body)
        self.buildings.setFilters(QgsMapLayerProxyModel.PolygonLayer)
        self.buildings.setAllowEmptyLayer(True)
        from ..engine.sources import DEFAULT_ROAD_CLASSES
        self.road_classes = QLineEdit(",".join(DEFAULT_ROAD_CLASSES), body)
        self.steps = QSpinBox(body)
        self.steps.setRange(1, 100)
        self.steps.setValue(12)
        self.schedule = QComboBox(body)
        self.schedule.addItems(["cosine", "linear", "log"])
        self.seed = QSpinBox(body)
        self.seed.setRange(0, 2 ** 31 - 1)
        self.model = QgsFileWidget(body)
        self.model.setFilter("COHO GMAE model (*.pt)")
        self.model.lineEdit().setPlaceholderText("the shipped model")
        form.addRow("Tool", self.tool)
        form.addRow("Roads", self.roads)
        form.addRow("Buildings", self.buildings)
        form.addRow("Road classes", self.road_classes)
        form.addRow("Steps T", self.steps)
        form.addRow("Schedule", self.schedule)
        form.addRow("Seed", self.seed)
        form.addRow("GMAE model", self.model)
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
        layout.addLayout(form)
        layout.addLayout(buttons)
        layout.addWidget(self.progress)
        layout.addWidget(self.log)
        self.setWidget(body)
        self.run_button.clicked.connect(self.run)
        self.cancel_button.clicked.connect(self.cancel)
        self.task: Optional[QgsProcessingAlgRunnerTask] = None
        self._keep: tuple = ()   # context, feedback and algorithm must outlive the task

    def parameters(self, algorithm=None) -> Dict:
        """The chosen tool's parameters; the layout options only where ``algorithm`` (if given) has them."""
        params = {"ROADS": self.roads.currentLayer(), "ROAD_CLASSES": self.road_classes.text(),
                  "STEPS": self.steps.value(), "SCHEDULE": self.schedule.currentIndex(), "SEED": self.seed.value()}
        if self.model.filePath():
            params["GMAE_MODEL"] = self.model.filePath()
        if self.buildings.currentLayer() is not None:
            params["BUILDINGS"] = self.buildings.currentLayer()
        for output in TOOLS[self.tool.currentData()][1]:
            params[output] = "TEMPORARY_OUTPUT"
        if algorithm is not None:
            params = {k: v for k, v in params.items() if algorithm.parameterDefinition(k) is not None}
        return params

    def run(self) -> Optional[QgsProcessingAlgRunnerTask]:
        """Start the chosen tool as a background task (returns it; None if the input is incomplete)."""
        if self.roads.currentLayer() is None:
            self.log.appendPlainText("Choose a roads layer first.")
            return None
        algorithm = QgsApplication.processingRegistry().createAlgorithmById(self.tool.currentData())
        if algorithm is None:
            self.log.appendPlainText("The COHO Processing provider is not loaded.")
            return None
        context = QgsProcessingContext()
        context.setProject(QgsProject.instance())
        feedback = _Feedback()
        feedback.progressChanged.connect(lambda value: self.progress.setValue(int(value)))
        feedback.message.connect(self.log.appendPlainText)
        task = QgsProcessingAlgRunnerTask(algorithm, self.parameters(algorithm), context, feedback)
        task.executed.connect(lambda ok, results: self.finished(ok, results, context))
        self._keep = (context, feedback, algorithm)
        self.task = task
        self.progress.setValue(0)
        self.run_button.setEnabled(False)
        self.cancel_button.setEnabled(True)
        self.log.appendPlainText(f"Running {self.tool.currentText()} ...")
        QgsApplication.taskManager().addTask(task)
        return task

    def cancel(self) -> None:
        if self._keep:
            self._keep[1].cancel()
        if self.task is not None:
            self.task.cancel()

    def finished(self, ok: bool, results: Dict, context: QgsProcessingContext) -> None:
        """Add the result layers to the project (main thread) and re-enable the dock."""
        self.run_button.setEnabled(True)
        self.cancel_button.setEnabled(False)
        if not ok or not results:
            self.log.appendPlainText("Cancelled or failed; nothing was added.")
            self.task, self._keep = None, ()
            return
        for output in TOOLS[self.tool.currentData()][1]:
            layer = context.takeResultLayer(results.get(output, "")) if output in results else None
            if layer is None:
                continue
            layer.setName("layout" if output == "OUTPUT" else output.replace("OUTPUT_", "").lower())
            style_buildings(layer)
            QgsProject.instance().addMapLayer(layer)
            self.log.appendPlainText(f"Added {layer.name()}: {layer.featureCount()} features")
        self.progress.setValue(100)
        self.task, self._keep = None, ()
