"""Hostile inputs through the real command line, one process each (issue 23).

Every refused run must end with exit 2 and exactly one ``error: ...`` line on stderr, no traceback, every
input byte for byte as it was and nothing at or beside its destination (each case writes into a folder of its
own that must stay empty). Features with coordinates that are not finite numbers are not an error: they are
dropped, counted and named in prepare's summary (exit 0).

The inputs are small: a 3 x 3 block street grid with three houses a block, made once per module, and the
shipped models (or copies of them made broken on purpose).
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path
from typing import Dict, Iterable, List, Optional

import pytest
from shapely.geometry import LineString, MultiLineString, Point, Polygon, box

from tests.conftest import ROOT, demo_pbf, digest
from tests.engine.vectors import grid_roads, write_layer

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

MODELS = ROOT / "resources" / "models"
NAN, INF = float("nan"), float("inf")
X0, Y0 = 600000.0, 4500000.0


# ------------------------------------------------------------------------------------------------ running

def run_cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run(["/usr/bin/python3" if Path("/usr/bin/python3").exists() else sys.executable,
                           "-m", "engine", *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=300)


def error_lines(stderr: str) -> List[str]:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def digests(paths: Iterable) -> Dict[str, str]:
    return {str(p): digest(str(p)) for p in paths if Path(p).is_file()}


def refused(args: List, inputs: Iterable, out: Optional[Path] = None, match: Optional[str] = None) -> str:
    """Run the CLI; assert the refusal (exit 2, one ``error:`` line, no traceback), the inputs unchanged and
    ``out`` (the case's own destination folder) empty. Returns the error line."""
    inputs = [Path(p) for p in inputs]
    before = digests(inputs)
    assert len(before) == len(inputs), "an input file is missing before the run"
    result = run_cli(*args)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 2, (result.returncode, result.stderr[-3000:])
    errors = error_lines(result.stderr)
    assert len(errors) == 1, result.stderr
    if match is not None:
        assert match.lower() in errors[0].lower(), errors[0]
    assert digests(inputs) == before, "an input changed"
    if out is not None:
        assert not out.exists() or sorted(os.listdir(out)) == [], sorted(os.listdir(out))
    return errors[0]


def summary_of(stdout: str) -> Dict[str, str]:
    rows = {}
    for line in stdout.splitlines():
        parts = line.split()
        if line.startswith("  ") and len(parts) == 2:
            rows[parts[0]] = parts[1]
    return rows


# ----------------------------------------------------------------------------------------------- the inputs

def houses(x0: float = X0, y0: float = Y0, spacing: float = 100.0) -> List[Polygon]:
    out = []
    for i in range(3):
        for j in range(3):
            x, y = x0 + i * spacing, y0 + j * spacing
            out += [box(x + 10, y + 10, x + 30, y + 40), box(x + 50, y + 10, x + 80, y + 30),
                    box(x + 20, y + 60, x + 45, y + 90)]
    return out


def city_file(folder: Path, name: str, roads_epsg: int = 32618, spacing: float = 100.0,
              with_houses: bool = True) -> Path:
    from engine.graph.citygraph import prepare
    from engine.graph.graph_file import write_city_graph
    sources = [write_layer(str(folder / f"{name}_roads.gpkg"), grid_roads(spacing=spacing), epsg=roads_epsg)]
    if with_houses:
        sources.append(write_layer(str(folder / f"{name}_houses.gpkg"), houses(spacing=spacing), epsg=roads_epsg,
                                   fields={"height": ["9"] * 27}))
    path = folder / f"{name}.gpkg"
    write_city_graph(prepare(sources, name=name), str(path))
    return path


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The shared inputs: roads and houses, city graphs, a layout of the tiny city."""
    folder = tmp_path_factory.mktemp("hostile")
    roads = Path(write_layer(str(folder / "roads.gpkg"), grid_roads()))
    homes = Path(write_layer(str(folder / "houses.gpkg"), houses(), fields={"height": ["9"] * 27}))
    city = city_file(folder, "tiny")
    layout = folder / "layout.gpkg"
    result = run_cli("generate", city, "-o", layout, "--workers", "1", "--steps", "2")
    assert result.returncode == 0, result.stderr
    return {"folder": folder, "roads": roads, "houses": homes, "city": city, "layout": layout,
            "roads_only": city_file(folder, "bare", with_houses=False),
            "other_crs": city_file(folder, "zone33", roads_epsg=32633),
            "other_blocks": city_file(folder, "wide", spacing=120.0)}


@pytest.fixture
def out(tmp_path) -> Path:
    """The case's own destination folder (must stay empty when the run is refused)."""
    folder = tmp_path / "out"
    folder.mkdir()
    return folder


def copy(source: Path, target: Path) -> Path:
    shutil.copyfile(source, target)
    return target


def sql(path: Path, *statements: str) -> Path:
    """Run SQL statements on a GeoPackage through GDAL (whose SQLite has the functions its triggers call)."""
    from osgeo import gdal
    gdal.UseExceptions()
    dataset = gdal.OpenEx(str(path), gdal.OF_VECTOR | gdal.OF_UPDATE)
    for statement in statements:
        dataset.ExecuteSQL(statement)
    dataset = None
    return path


def model_file(path: Path, payload: Dict) -> Path:
    import torch
    torch.save(payload, str(path))
    return path


def shipped(name: str) -> Dict:
    import torch
    return torch.load(str(MODELS / name), map_location="cpu", weights_only=True)


# ---------------------------------------------------------------------------------------------- prepare

def test_prepare_truncated_pbf(tmp_path, out):
    truncated = tmp_path / "truncated.osm.pbf"
    truncated.write_bytes(Path(demo_pbf()).read_bytes()[:150_000])
    refused(["prepare", truncated, "-o", out / "city.gpkg", "--quiet"], [truncated], out, "truncated or corrupt")


def test_prepare_text_file(tmp_path, out):
    notes = tmp_path / "roads.gpkg"
    notes.write_text("not a GeoPackage\n")
    refused(["prepare", notes, "-o", out / "city.gpkg", "--quiet"], [notes], out, "not a vector data source")


def test_prepare_error_with_the_progress_bar_on(tmp_path, out):
    """Without --quiet the bar is on stderr too: the error still gets a line of its own."""
    notes = tmp_path / "roads.gpkg"
    notes.write_text("not a GeoPackage\n")
    refused(["prepare", notes, "-o", out / "city.gpkg"], [notes], out, "not a vector data source")


def test_prepare_empty_file(tmp_path, out):
    empty = tmp_path / "roads.geojson"
    empty.write_bytes(b"")
    refused(["prepare", empty, "-o", out / "city.gpkg", "--quiet"], [empty], out)


def test_prepare_layer_without_crs(tmp_path, out):
    roads = Path(write_layer(str(tmp_path / "roads.gpkg"), grid_roads(), epsg=None))
    refused(["prepare", roads, "-o", out / "city.gpkg", "--quiet"], [roads], out, "no CRS")


def test_prepare_unreadable_crs_option(tmp_path, out):
    roads = Path(write_layer(str(tmp_path / "roads.gpkg"), grid_roads(), epsg=None))
    refused(["prepare", roads, "--crs", "EPSG:999999", "-o", out / "city.gpkg", "--quiet"], [roads], out,
            "cannot read the CRS")


def test_prepare_only_points(tmp_path, out):
    points = Path(write_layer(str(tmp_path / "points.gpkg"), [Point(X0, Y0), Point(X0 + 5, Y0)]))
    refused(["prepare", points, "-o", out / "city.gpkg", "--quiet"], [points], out, "no line or polygon layer")


def test_prepare_missing_layer_name(world, out):
    refused(["prepare", f"{world['roads']}|layername=streets", "-o", out / "city.gpkg", "--quiet"], [world["roads"]],
            out,
            "no layer named 'streets'")


def test_prepare_lines_enclosing_nothing(tmp_path, out):
    lines = [LineString([(X0, Y0), (X0 + 500, Y0)]), LineString([(X0, Y0 + 100), (X0 + 500, Y0 + 100)])]
    roads = Path(write_layer(str(tmp_path / "parallel.gpkg"), lines))
    refused(["prepare", roads, "--no-close-boundary", "-o", out / "city.gpkg", "--quiet"], [roads], out,
            "enclose no area")


def test_prepare_every_road_not_finite(tmp_path, out):
    lines = [LineString([(X0, Y0), (NAN, Y0 + 100)]), LineString([(X0, Y0), (X0 + 100, INF)])]
    roads = Path(write_layer(str(tmp_path / "roads.gpkg"), lines))
    refused(["prepare", roads, "-o", out / "city.gpkg", "--quiet"], [roads], out,
            "2 with a coordinate that is not a finite")


def test_prepare_every_block_not_finite(world, tmp_path, out):
    blocks = Path(write_layer(str(tmp_path / "blocks.gpkg"),
                              [Polygon([(X0, Y0), (NAN, Y0 + 5), (X0 + 5, Y0 + 9)])]))
    refused(["prepare", world["roads"], world["houses"], "--blocks", blocks, "-o", out / "city.gpkg", "--quiet"],
            [blocks, world["roads"], world["houses"]], out, "no block polygon read")


def test_prepare_buildings_in_another_crs(world, tmp_path, out):
    """The houses' UTM 18N coordinates declared as UTM 33N: they land 9 zones away from the roads."""
    wrong = Path(write_layer(str(tmp_path / "houses.gpkg"), houses(), epsg=32633))
    refused(["prepare", world["roads"], wrong, "-o", out / "city.gpkg", "--quiet"], [world["roads"], wrong], out,
            "is the layer's CRS (EPSG:32633)")


def test_prepare_buildings_not_transformable(world, tmp_path, out):
    """UTM metres declared as degrees: no building can be transformed to the roads' CRS."""
    wrong = Path(write_layer(str(tmp_path / "houses.gpkg"), houses(), epsg=4326))
    refused(["prepare", world["roads"], wrong, "-o", out / "city.gpkg", "--quiet"], [world["roads"], wrong], out,
            "can be transformed")


def test_prepare_output_is_an_input(world, tmp_path):
    roads = copy(world["roads"], tmp_path / "roads.gpkg")
    refused(["prepare", roads, "-o", roads, "--quiet"], [roads], None, "never overwritten")


def test_prepare_mixed_line_and_multiline_geojson(tmp_path, out):
    """GeoJSON mixing LineString and MultiLineString declares no single geometry type: read as roads."""
    lines = grid_roads()
    mixed = lines[:4] + [MultiLineString([lines[4].coords, lines[5].coords])] + lines[6:]
    roads = Path(write_layer(str(tmp_path / "roads.geojson"), mixed, driver="GeoJSON"))
    before = digest(str(roads))
    result = run_cli("prepare", roads, "-o", out / "city.gpkg", "--quiet")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    assert summary_of(result.stdout)["blocks"] == "9" and digest(str(roads)) == before


@pytest.mark.parametrize("kind", ["roads_nan", "roads_inf", "buildings_nan", "buildings_inf", "blocks_nan"])
def test_prepare_drops_features_with_coordinates_that_are_not_finite(world, tmp_path, out, kind):
    """Not an error: the feature is dropped, counted in the report and named in the summary."""
    what, value = kind.split("_")
    bad = NAN if value == "nan" else INF
    roads, homes = world["roads"], world["houses"]
    if what == "roads":
        roads = Path(write_layer(str(tmp_path / "roads.gpkg"),
                                 grid_roads() + [LineString([(X0 + 50, Y0 + 50), (bad, Y0 + 60)])]))
        args = [roads, homes]
    elif what == "buildings":
        homes = Path(write_layer(str(tmp_path / "houses.gpkg"),
                                 houses() + [Polygon([(X0 + 5, Y0 + 5), (X0 + 8, bad), (X0 + 8, Y0 + 8)])]))
        args = [roads, homes]
    else:
        squares = [box(X0 + i * 100, Y0 + j * 100, X0 + i * 100 + 90, Y0 + j * 100 + 90)
                   for i in range(3) for j in range(3)]
        blocks = Path(write_layer(str(tmp_path / "blocks.gpkg"),
                                  squares + [Polygon([(X0 + 1, Y0 + 1), (bad, Y0 + 5), (X0 + 5, Y0 + 9)])]))
        args = ["--blocks", blocks, homes]
    inputs = [a for a in args if isinstance(a, Path)]
    before = digests(inputs)
    result = run_cli("prepare", *args, "-o", out / "city.gpkg", "--quiet")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    summary = summary_of(result.stdout)
    assert summary[f"{what}_nonfinite_dropped"] == "1", result.stdout
    assert summary["blocks"] == "9" and summary["buildings"] == "27", result.stdout
    report = json.loads(dict(sqlite3.connect(out / "city.gpkg").execute("SELECT key, value FROM metadata"))["report"])
    assert report[f"{what}_nonfinite_dropped"] == 1
    assert digests(inputs) == before


def test_prepare_same_blocks_in_any_crs(tmp_path, out):
    """A 6 x 6 block grid whose outer streets meet the others at T-junctions, drawn in UTM and reprojected
    to EPSG:4326 (the junctions then miss by about 1e-9 m): 36 blocks both ways."""
    from osgeo import osr
    lines = grid_roads(n=7, overhang=0.0)
    utm, wgs84 = osr.SpatialReference(), osr.SpatialReference()
    for srs, code in ((utm, 32618), (wgs84, 4326)):
        srs.ImportFromEPSG(code)
        srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    to_degrees = osr.CoordinateTransformation(utm, wgs84)
    degrees = [LineString([to_degrees.TransformPoint(x, y)[:2] for x, y in line.coords]) for line in lines]
    counts = {}
    for name, layer in (("utm", write_layer(str(tmp_path / "utm.gpkg"), lines)),
                        ("wgs84", write_layer(str(tmp_path / "wgs84.geojson"), degrees, epsg=4326,
                                              driver="GeoJSON"))):
        result = run_cli("prepare", layer, "-o", out / f"{name}.gpkg", "--quiet")
        assert result.returncode == 0, result.stderr
        counts[name] = summary_of(result.stdout)["blocks"]
    assert counts == {"utm": "36", "wgs84": "36"}


# ------------------------------------------------------------------------------------ city graph files

def broken_city(world, tmp_path, *statements: str) -> Path:
    return sql(copy(world["city"], tmp_path / "broken.gpkg"), *statements)


CITY_DAMAGE = {
    "missing_column": ("ALTER TABLE blocks DROP COLUMN s_area", "no column 's_area'"),
    "null_block_geometry": ("UPDATE blocks SET geom = NULL WHERE block_id = 3", "has no geometry"),
    "null_building_geometry": ("UPDATE buildings SET geom = NULL WHERE building_id = 2", "has no geometry"),
    "duplicate_block_id": ("UPDATE blocks SET block_id = 0 WHERE block_id = 1", "block ids"),
    "building_in_no_block": ("UPDATE buildings SET block_id = 99 WHERE building_id = 0", "names no block"),
    "edge_to_no_block": ("UPDATE block_edges SET dst = 99 WHERE fid = 1", "names no block"),
    "format_version": ("UPDATE metadata SET value = '99' WHERE key = 'format_version'", "city graph format"),
    # SQLite keeps text in a REAL or INTEGER column; OGR read it as 0
    "text_in_a_real_column": ("UPDATE blocks SET s_area = 'abc' WHERE block_id = 2",
                              "column 's_area' of layer 'blocks' holds the text 'abc'"),
    "text_as_a_height": ("UPDATE buildings SET height = 'tall' WHERE building_id = 1",
                         "column 'height' of layer 'buildings' holds the text 'tall'"),
    "text_in_an_integer_column": ("UPDATE blocks SET known = 'yes' WHERE block_id = 0",
                                  "column 'known' of layer 'blocks' holds the text 'yes'"),
    "bytes_in_a_real_column": ("UPDATE buildings SET inside_share = x'00ff' WHERE building_id = 0",
                               "column 'inside_share' of layer 'buildings'"),
}


@pytest.mark.parametrize("damage", sorted(CITY_DAMAGE))
def test_codec_eval_broken_city_graph(world, tmp_path, out, damage):
    statement, match = CITY_DAMAGE[damage]
    city = broken_city(world, tmp_path, statement)
    refused(["codec-eval", city, "--json", out / "codec.json", "--quiet"], [city], out, match)


def test_codec_eval_given_an_osm_file(out):
    pbf = demo_pbf()
    refused(["codec-eval", pbf, "--json", out / "codec.json", "--quiet"], [pbf], out, "city graph")


def test_generate_city_graph_missing_column(world, tmp_path, out):
    city = broken_city(world, tmp_path, "ALTER TABLE buildings DROP COLUMN height")
    refused(["generate", city, "-o", out / "layout.gpkg"], [city], out, "no column 'height'")


def test_train_bvae_city_with_null_geometry(world, tmp_path, out):
    city = broken_city(world, tmp_path, "UPDATE blocks SET geom = NULL WHERE block_id = 0")
    refused(["train-bvae", city, "-o", out / "bvae.pt", "--quiet"], [city], out, "has no geometry")


def test_train_bvae_broken_checkpoint(world, tmp_path, out):
    checkpoint = tmp_path / "run.ckpt"
    checkpoint.write_bytes(b"PK\x03\x04 half a zip file")
    refused(["train-bvae", world["city"], "-o", out / "bvae.pt", "--batch", "1", "--epochs", "1", "--resume",
             "--checkpoint", checkpoint, "--quiet"], [world["city"], checkpoint], out, "not a readable model file")


# ------------------------------------------------------------------------------------------ model files

def broken_bvae(tmp_path, change) -> Path:
    payload = shipped("bvae.pt")
    change(payload)
    return model_file(tmp_path / "bvae.pt", payload)


def _nan_weight(payload):
    name = next(k for k, v in payload["state"].items() if v.is_floating_point())
    payload["state"][name] = payload["state"][name].clone()
    payload["state"][name].view(-1)[0] = NAN


def _config_with(key, value):
    def change(payload):
        config = json.loads(payload["config"])
        config[key] = value
        payload["config"] = json.dumps(config)
    return change


BVAE_DAMAGE = {
    "only_format_key": (lambda p: [p.pop(k) for k in list(p) if k != "format"], "has no 'config'"),
    "unknown_config_key": (_config_with("wings", 2), "unknown key(s) 'wings'"),
    "config_not_json": (lambda p: p.update(config="{rows: 6,"), "'config' is not JSON"),
    "inf_normaliser": (lambda p: p.update(norm_std=p["norm_std"].clone().fill_(INF)), "NaN or infinite"),
    "bins_of_other_size": (lambda p: p.update(dimq_edges=p["dimq_edges"][:10]), "do not fit its latent"),
}


@pytest.mark.parametrize("damage", sorted(BVAE_DAMAGE))
def test_bvae_eval_broken_model(world, tmp_path, out, damage):
    change, match = BVAE_DAMAGE[damage]
    model = broken_bvae(tmp_path, change)
    refused(["bvae-eval", world["city"], "--model", model, "--json", out / "eval.json"], [model, world["city"]],
            out, match)


def test_bvae_eval_city_without_occupied_blocks(world, out):
    refused(["bvae-eval", world["roads_only"], "--model", MODELS / "bvae.pt", "--json", out / "eval.json"],
            [world["roads_only"], MODELS / "bvae.pt"], out, "no occupied block")


def test_train_gmae_city_without_codes(world, out):
    refused(["train-gmae", world["roads_only"], "--bvae", MODELS / "bvae.pt", "-o", out / "gmae.pt", "--steps", "2",
             "--quiet"], [world["roads_only"]], out, "no block with a code")


def broken_gmae(tmp_path, change) -> Path:
    payload = shipped("gmae.pt")
    change(payload)
    return model_file(tmp_path / "gmae.pt", payload)


GMAE_DAMAGE = {
    "nan_weight": (_nan_weight, "NaN or infinite"),
    "no_bvae_record": (lambda p: p.pop("bvae_sha256"), "does not record which block VAE"),
    "other_bvae_record": (lambda p: p.update(bvae_sha256="0" * 64), "another block VAE"),
}


@pytest.mark.parametrize("damage", sorted(GMAE_DAMAGE))
def test_generate_broken_gmae(world, tmp_path, out, damage):
    change, match = GMAE_DAMAGE[damage]
    model = broken_gmae(tmp_path, change)
    refused(["generate", world["city"], "--model", model, "-o", out / "layout.gpkg"], [model, world["city"]], out,
            match)


def test_generate_with_another_block_vae(world, tmp_path, out):
    """A block VAE other than the one the shipped GMAE learnt the codes of (one weight changed)."""
    def retrained(payload):
        name = next(k for k, v in payload["state"].items() if v.is_floating_point())
        payload["state"][name] = payload["state"][name] * 1.001
    model = broken_bvae(tmp_path, retrained)
    refused(["generate", world["city"], "--bvae", model, "-o", out / "layout.gpkg"], [model, world["city"]], out,
            "another block VAE")


@pytest.mark.parametrize("extra, match", [(["--typical-height", "0.5"], "at least 2"),
                                          (["--typical-height", "nan"], "finite number"),
                                          (["--typical-height", "20", "--model-heights"], "not allowed with")])
def test_generate_typical_height_refused(world, out, extra, match):
    refused(["generate", world["city"], "-o", out / "layout.gpkg", *extra], [world["city"]], out, match)


# --------------------------------------------------------------------------------------------- evaluate

def test_evaluate_given_a_city_graph_file(world, out):
    refused(["evaluate", "--real", world["city"], "--generated", world["city"], "--json", out / "eval.json"],
            [world["city"]], out, "city graph file")


def test_evaluate_layout_of_a_city_in_another_crs(world, out):
    refused(["evaluate", "--real", world["other_crs"], "--generated", world["layout"], "--json", out / "e.json"],
            [world["other_crs"], world["layout"]], out, "another CRS")


def test_evaluate_layout_of_other_blocks(world, out):
    refused(["evaluate", "--real", world["other_blocks"], "--generated", world["layout"], "--json", out / "e.json"],
            [world["other_blocks"], world["layout"]], out, "is not block")


def test_evaluate_layout_of_a_city_with_fewer_blocks(world, tmp_path, out):
    layout = sql(copy(world["layout"], tmp_path / "layout.gpkg"), "DELETE FROM blocks WHERE block_id = 8")
    refused(["evaluate", "--real", world["city"], "--generated", layout, "--json", out / "e.json"], [layout], out,
            "are not the 9 blocks")


def test_evaluate_layout_with_a_null_building(world, tmp_path, out):
    layout = sql(copy(world["layout"], tmp_path / "layout.gpkg"), "UPDATE buildings SET geom = NULL WHERE fid = 1")
    refused(["evaluate", "--real", world["city"], "--generated", layout, "--json", out / "e.json"], [layout], out,
            "has no geometry")


# ------------------------------------------------------------------------------------------------ probe

def test_probe_labels_without_crs(world, tmp_path, out):
    labels = Path(write_layer(str(tmp_path / "tracts.gpkg"), [box(X0 - 10, Y0 - 10, X0 + 310, Y0 + 310)],
                              epsg=None, fields={"income": [1.0]}))
    refused(["probe", world["city"], "--labels", labels, "--field", "income", "-o", out / "probe.gpkg"],
            [labels, world["city"]], out, "no CRS")


def test_probe_labels_all_nan(world, tmp_path, out):
    tracts = [box(X0 - 10, Y0 - 10, X0 + 150, Y0 + 310), box(X0 + 150, Y0 - 10, X0 + 310, Y0 + 310)]
    labels = Path(write_layer(str(tmp_path / "tracts.gpkg"), tracts, fields={"income": [NAN, NAN]}))
    refused(["probe", world["city"], "--labels", labels, "--field", "income", "-o", out / "probe.gpkg"],
            [labels, world["city"]], out, "no value")


# ------------------------------------------------------------------------------------------------- plot

def test_plot_given_a_city_graph_as_layout(world, out):
    refused(["plot", world["city"], world["city"], "-o", out / "plot.png"], [world["city"]], out, "city graph file")


def test_text_in_a_number_column_of_a_real_city_graph_is_named(helsinki_graph, tmp_path):
    """Helsinki's city graph with one building's height and one block's area made text: each named, not 0."""
    from engine.graph.graph_file import read_city_graph, write_city_graph
    from engine.common.errors import InputError
    city = tmp_path / "helsinki.gpkg"
    write_city_graph(helsinki_graph, str(city))
    assert len(read_city_graph(str(city)).heights) == len(helsinki_graph.heights)
    for statement, match in (
            ("UPDATE buildings SET height = 'abc' WHERE building_id = 7",
             "column 'height' of layer 'buildings' holds the text 'abc'"),
            ("UPDATE blocks SET s_area = 'n/a' WHERE block_id = 11",
             "column 's_area' of layer 'blocks' holds the text 'n/a'")):
        damaged = sql(copy(city, tmp_path / "damaged.gpkg"), statement)
        before = digest(str(damaged))
        with pytest.raises(InputError, match=match) as refusal:
            read_city_graph(str(damaged))
        assert str(damaged) in str(refusal.value)
        assert digest(str(damaged)) == before
