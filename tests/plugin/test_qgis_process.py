"""The plugin from the command line: qgis_process enables it from its zip and runs two of its tools."""

import json
import os
import shutil
import subprocess
import zipfile

import pytest

QGIS_PROCESS = shutil.which("qgis_process.bin") or "/usr/bin/qgis_process.bin"


@pytest.mark.skipif(not os.path.exists(QGIS_PROCESS), reason="qgis_process.bin comes with the qgis package")
def test_qgis_process_runs_build_city_graph_and_generate(tmp_path, helsinki_pbf):
    from tests.plugin.test_package import ROOT
    import sys
    sys.path.insert(0, str(ROOT / "scripts"))
    import package
    # a fresh QGIS settings folder (as a user's profile) with the plugin installed from the zip
    config = tmp_path / "config"
    plugins = config / "profiles" / "default" / "python" / "plugins"
    plugins.mkdir(parents=True)
    zipfile.ZipFile(package.build(tmp_path / "dist")).extractall(plugins)
    env = dict(os.environ, HOME=str(tmp_path), QGIS_CUSTOM_CONFIG_PATH=str(config), QT_QPA_PLATFORM="offscreen")
    enable = subprocess.run([QGIS_PROCESS, "plugins", "enable", "coho_qgis"], env=env, capture_output=True,
                            text=True, timeout=120)
    assert enable.returncode == 0, enable.stdout + enable.stderr
    out = tmp_path / "blocks.gpkg"
    run = subprocess.run([QGIS_PROCESS, "--json", "run", "coho:buildcitygraph", "--",
                          f"ROADS={helsinki_pbf}|layername=lines", f"OUTPUT_BLOCKS={out}"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    result = json.loads(run.stdout[run.stdout.index("{"):])
    assert result["results"]["OUTPUT_BLOCKS"].startswith(str(out))
    from osgeo import ogr
    data = ogr.Open(str(out))
    assert data.GetLayer(0).GetFeatureCount() > 30
    # the README's example: buildings with heights from roads alone, with the shipped models inside the zip
    layout = tmp_path / "out.gpkg"
    run = subprocess.run([QGIS_PROCESS, "--json", "run", "coho:generatelayout", "--",
                          f"ROADS={helsinki_pbf}|layername=lines", f"OUTPUT={layout}"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    written = ogr.Open(str(layout))           # the dataset must outlive its layer
    rows = [(f.GetField("height"), f.GetField("source")) for f in written.GetLayer(0)]
    assert len(rows) > 100 and all(h is not None and h > 0 for h, _ in rows)
    assert {source for _, source in rows} == {"generated"}
