"""The command line end to end on real data."""

import json
import subprocess
import sys

from tests.conftest import QUEENS_WINDOW, ROOT


def run(*args):
    result = subprocess.run([sys.executable, "-m", "engine", *args], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_help_for_each_command():
    for command in ("prepare", "codec-eval"):
        assert "usage:" in run(command, "--help")


def test_prepare_then_codec_eval(tmp_path, queens_pbf):
    city = tmp_path / "queens.gpkg"
    out = run("prepare", queens_pbf, "-o", str(city), "--bbox=" + ",".join(map(str, QUEENS_WINDOW)), "--quiet")
    assert "occupied_blocks" in out and city.exists()
    report = tmp_path / "codec.json"
    run("codec-eval", str(city), "--json", str(report), "--decoded", str(tmp_path / "d.gpkg"),
        "--png", str(tmp_path / "d.png"), "--quiet")
    metrics = json.loads(report.read_text())
    assert {"overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct",
            "n_blocks", "n_buildings", "buildings_dropped"} <= set(metrics)
    assert metrics["n_buildings"] > 1000
    assert (tmp_path / "d.png").stat().st_size > 10000
