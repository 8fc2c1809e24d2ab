"""Fixtures for the QGIS side: the COHO provider registered with Processing."""

import pytest


@pytest.fixture()
def coho_provider(qgis_processing):
    from qgis.core import QgsApplication
    from coho_qgis.processing.provider import CohoProvider
    provider = CohoProvider()
    QgsApplication.processingRegistry().addProvider(provider)
    yield provider
    QgsApplication.processingRegistry().removeProvider(provider)
