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


def imported_modules(*args):
    """The top-level module names that ``python3 -m engine ARGS`` imports (from ``-X importtime``)."""
    result = subprocess.run([sys.executable, "-X", "importtime", "-m", "engine", *args], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    return {line.split("|")[-1].strip().split(".")[0] for line in result.stderr.splitlines()
            if line.startswith("import time:")}


def test_only_the_model_commands_load_torch(tmp_path, queens_pbf):
    """prepare and codec-eval run no model and do not import torch (with the modules that need it, 0.8 s
    and 185 MB of every process here); nor does generate --help, whose defaults are ``engine.generation.options``'."""
    assert "torch" not in imported_modules("generate", "--help")
    assert "torch" not in imported_modules("--help")
    city = tmp_path / "queens.gpkg"
    modules = imported_modules("prepare", queens_pbf, "-o", str(city),
                               "--bbox=" + ",".join(map(str, QUEENS_WINDOW)), "--quiet")
    assert city.exists() and "osgeo" in modules and "torch" not in modules
    modules = imported_modules("codec-eval", str(city), "--json", str(tmp_path / "codec.json"), "--quiet")
    assert (tmp_path / "codec.json").exists() and "shapely" in modules and "torch" not in modules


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


def test_generate_evaluate_and_plot_with_every_method(tmp_path, tiny_models, queens_window_graph):
    from engine.graph.graph_file import write_city_graph
    folder = tiny_models[4]
    city = tmp_path / "queens.gpkg"
    write_city_graph(queens_window_graph, str(city))
    models = ("--bvae", str(folder / "bvae.pt"), "--model", str(folder / "gmae.pt"))
    layouts = []
    for method in ("gmae", "copy", "independent", "random"):
        out = tmp_path / f"{method}.gpkg"
        printed = run("generate", str(city), "-o", str(out), "--method", method, "--prior-fraction", "0.3",
                      "--steps", "4", *models)
        assert "blocks_generated" in printed
        report = tmp_path / f"{method}.json"
        run("evaluate", "--real", str(city), "--generated", str(out), "--json", str(report))
        scores = json.loads(report.read_text())
        assert {"cts", "ct_real", "ct_gen", "wd_5d", "wd_co", "overlap_pct", "out_block_pct",
                "n_blocks_scored"} <= set(scores) and scores["n_blocks_scored"] > 0
        layouts.append(str(out))
    png = tmp_path / "panels.png"
    run("plot", str(city), *layouts[:2], "--titles", "gmae,copy", "-o", str(png))
    assert png.stat().st_size > 20000
    result = subprocess.run([sys.executable, "-m", "engine", "plot", str(city), layouts[0], "--titles", "a,b",
                             "-o", str(png)], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 2 and "--titles names 2 panels for 1 layouts" in result.stderr
