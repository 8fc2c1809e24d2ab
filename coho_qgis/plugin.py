"""The plugin object: registers the COHO Processing provider (and, with a GUI, its menu)."""

from __future__ import annotations

from qgis.core import QgsApplication


class CohoPlugin:
    """Loaded by QGIS (``iface`` set) and by qgis_process (``iface`` None, only ``initProcessing``)."""

    def __init__(self, iface) -> None:
        self.iface = iface
        self.provider = None
        self.dock = None
        self.action = None

    def initProcessing(self) -> None:  # noqa: N802
        from .interrupts import watch
        watch()                              # qgis_process only: an early Ctrl-C stops the run (interrupts)
        from .processing.provider import CohoProvider
        provider = CohoProvider()
        # a refused duplicate is deleted by the registry: keep only a provider that was added
        self.provider = provider if QgsApplication.processingRegistry().addProvider(provider) else None

    def initGui(self) -> None:  # noqa: N802
        self.initProcessing()
        from qgis.PyQt.QtCore import Qt
        from qgis.PyQt.QtWidgets import QAction
        from .gui.dock import CohoDock
        self.dock = CohoDock(self.iface.mainWindow())
        self.dock.hide()
        self.iface.addDockWidget(Qt.RightDockWidgetArea, self.dock)
        from qgis.PyQt.QtGui import QIcon
        from .processing.provider import ICON
        self.action = QAction(QIcon(ICON), "COHO city layouts", self.iface.mainWindow())
        self.action.setCheckable(True)
        self.action.toggled.connect(self.dock.setVisible)
        self.action.toggled.connect(self.preload)
        self.iface.addPluginToMenu("&COHO", self.action)
        self.iface.addToolBarIcon(self.action)

    @staticmethod
    def preload(shown: bool) -> None:
        """The dock shown: its runs' native modules (torch among them) imported ahead, off the main thread."""
        if shown:
            from .threads import preload
            preload()

    def unload(self) -> None:
        if self.action is not None:
            for name, args in (("removePluginMenu", ("&COHO", self.action)), ("removeToolBarIcon", (self.action,))):
                if hasattr(self.iface, name):   # a full QGIS interface has both
                    getattr(self.iface, name)(*args)
            self.action = None
        if self.dock is not None:
            if hasattr(self.iface, "removeDockWidget"):
                self.iface.removeDockWidget(self.dock)
            self.dock.detach()
            self.dock.deleteLater()
            self.dock = None
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
