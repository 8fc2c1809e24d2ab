"""The plugin loads in QGIS, registers its provider, and unloads cleanly."""

import ast
from pathlib import Path

from qgis.core import QgsApplication

PLUGIN = Path(__file__).resolve().parents[2] / "coho_qgis"


def test_class_factory_and_lifecycle(qgis_iface):
    import coho_qgis
    plugin = coho_qgis.classFactory(qgis_iface)
    plugin.initGui()
    assert QgsApplication.processingRegistry().providerById("coho") is not None
    assert not plugin.action.icon().isNull()                 # the toolbar button has the plugin's icon
    plugin.unload()
    assert QgsApplication.processingRegistry().providerById("coho") is None


def test_qgis_process_mode_without_iface():
    import coho_qgis
    plugin = coho_qgis.classFactory(None)        # what qgis_process does
    plugin.initProcessing()
    try:
        algorithm = QgsApplication.processingRegistry().algorithmById("coho:buildcitygraph")
        assert algorithm is not None and "city blocks" in algorithm.shortHelpString()
        provider = QgsApplication.processingRegistry().providerById("coho")
        assert {a.id() for a in provider.algorithms()} == {
            "coho:buildcitygraph", "coho:fillmissingheights", "coho:completelayout", "coho:generatelayout",
            "coho:generatewithstyle", "coho:regeneratearea", "coho:learnfromcity", "coho:evaluatelayout",
            "coho:socioprobe"}
        assert not provider.icon().isNull()
        assert all(len(a.shortHelpString()) > 100 for a in provider.algorithms())
    finally:
        plugin.unload()


def test_plugin_modules_import_no_torch_at_top_level():
    """The provider must load without torch: torch is imported lazily, inside algorithms."""
    for path in PLUGIN.glob("**/*.py"):
        if "engine" in path.parts:
            continue
        tree = ast.parse(path.read_text())
        top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        names = [a.name for n in top for a in n.names] + [n.module or "" for n in top if isinstance(n, ast.ImportFrom)]
        assert not any(name.split(".")[0] == "torch" for name in names), path


def test_metadata_declares_processing_provider_and_minimum_version():
    import configparser
    meta = configparser.ConfigParser()
    meta.read(PLUGIN / "metadata.txt")
    general = meta["general"]
    for key in ("name", "description", "about", "version", "qgisMinimumVersion", "author", "email",
                "repository", "tracker"):
        assert general.get(key), key
    assert general["hasProcessingProvider"] == "yes" and general["qgisMinimumVersion"] == "3.22"


def test_missing_package_is_named_not_a_traceback(monkeypatch):
    import pytest
    from coho_qgis import deps
    monkeypatch.setitem(deps.DEBIAN_PACKAGE, "coho_missing_module", "python3-coho-missing")
    with pytest.raises(deps.MissingDependency, match="apt install python3-coho-missing"):
        deps.require(["numpy", "coho_missing_module"])
    deps.require(["numpy", "shapely"])          # present: no error
