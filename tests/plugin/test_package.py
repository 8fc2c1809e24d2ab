"""The plugin zip is what plugins.qgis.org accepts: one folder, metadata, LICENSE, no compiled files."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def plugin_zip(tmp_path_factory):
    sys.path.insert(0, str(ROOT / "scripts"))
    import package
    return package.build(tmp_path_factory.mktemp("dist"))


def test_zip_layout(plugin_zip):
    names = zipfile.ZipFile(plugin_zip).namelist()
    assert {n.split("/")[0] for n in names} == {"coho_qgis"}
    for required in ("coho_qgis/__init__.py", "coho_qgis/metadata.txt", "coho_qgis/LICENSE",
                     "coho_qgis/engine/__init__.py", "coho_qgis/processing/provider.py"):
        assert required in names
    assert not any("__pycache__" in n or n.endswith((".pyc", ".so")) for n in names)
    # the icon metadata.txt names is in the zip (the plugin manager, the toolbar and the provider show it)
    import configparser
    meta = configparser.ConfigParser()
    meta.read_string(zipfile.ZipFile(plugin_zip).read("coho_qgis/metadata.txt").decode("utf-8"))
    icon = meta["general"]["icon"]
    assert f"coho_qgis/{icon}" in names and icon.endswith(".png")
    assert "coho_qgis/resources/icon.svg" in names and "coho_qgis/resources/styles/buildings_height.qml" in names
    assert plugin_zip.stat().st_size < 25e6


@pytest.mark.skipif(shutil.which("bandit") is None, reason="bandit is installed by make setup")
def test_bandit_finds_nothing_of_medium_or_high_severity(plugin_zip, tmp_path):
    zipfile.ZipFile(plugin_zip).extractall(tmp_path)
    result = subprocess.run(["bandit", "-q", "-r", "-ll", str(tmp_path / "coho_qgis")], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
