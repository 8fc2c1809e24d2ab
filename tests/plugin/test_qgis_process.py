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


@pytest.mark.skipif(not os.path.exists(QGIS_PROCESS), reason="qgis_process.bin comes with the qgis package")
def test_qgis_process_interrupted_by_ctrl_c_fails_and_writes_nothing(tmp_path, queens_pbf):
    """SIGINT (Ctrl-C) during generation: qgis_process reports a failure (exit 1, no Results) within
    seconds and leaves no output file; with --json too (where qgis_process itself never looks at its
    events during a run: the COHO tools do, ``city_inputs.engine_progress``)."""
    import signal
    import time
    from tests.plugin.test_package import ROOT
    config = tmp_path / "config"
    plugins = config / "profiles" / "default" / "python" / "plugins"
    plugins.mkdir(parents=True)
    (plugins / "coho_qgis").symlink_to(ROOT / "coho_qgis")        # this working tree's plugin
    env = dict(os.environ, HOME=str(tmp_path), QGIS_CUSTOM_CONFIG_PATH=str(config), QT_QPA_PLATFORM="offscreen")
    enable = subprocess.run([QGIS_PROCESS, "plugins", "enable", "coho_qgis"], env=env, capture_output=True,
                            text=True, timeout=120)
    assert enable.returncode == 0, enable.stdout + enable.stderr
    out = tmp_path / "out.gpkg"

    def generate(*options):
        return subprocess.Popen([QGIS_PROCESS, *options, "run", "coho:generatelayout", "--",
                                 f"ROADS={queens_pbf}|layername=lines", f"OUTPUT={out}"],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    started = time.monotonic()
    process, lines, sent = generate(), [], None
    for line in process.stdout:                  # the step texts say when generation runs
        lines.append(line)
        if sent is None and "generation step 3 of" in line:     # after the bar's dots, maybe
            process.send_signal(signal.SIGINT)
            sent = time.monotonic()
    process.wait(timeout=60)
    text = "".join(lines)
    assert sent is not None, text[-2000:]
    assert process.returncode == 1 and "Results" not in text and "blocks generated" not in text, text[-2000:]
    assert "Cancelled: nothing was written" in text and time.monotonic() - sent < 5.0
    assert not out.exists() and not list(tmp_path.glob("out.gpkg*"))
    # --json: the same moment, found by time
    process = generate("--json")
    time.sleep(sent - started)
    process.send_signal(signal.SIGINT)
    sent = time.monotonic()
    text = process.communicate(timeout=60)[0]
    assert process.returncode == 1 and '"results"' not in text, text[-2000:]
    assert time.monotonic() - sent < 10.0 and not out.exists()
