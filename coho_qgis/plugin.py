"""The plugin object: registers the COHO Processing provider (and, with a GUI, its menu)."""

from __future__ import annotations

from qgis.core import QgsApplication


class CohoPlugin:
    """Loaded by QGIS (``iface`` set) and by qgis_process (``iface`` None, only ``initProcessing``)."""

    def __init__(self, iface) -> None:
        self.iface = iface
        self.provider = None

    def initProcessing(self) -> None:  # noqa: N802
        from .processing.provider import CohoProvider
        provider = CohoProvider()
        # a refused duplicate is deleted by the registry: keep only a provider that was added
        self.provider = provider if QgsApplication.processingRegistry().addProvider(provider) else None

    def initGui(self) -> None:  # noqa: N802
        self.initProcessing()

    def unload(self) -> None:
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
