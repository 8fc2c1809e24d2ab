"""COHO for QGIS: the QGIS entry point. Nothing heavy happens at import or in ``classFactory``."""


def classFactory(iface):  # noqa: N802  (the name QGIS looks for)
    from .plugin import CohoPlugin
    return CohoPlugin(iface)
