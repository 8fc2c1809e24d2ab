"""Regressions found by an independent battery of hostile command lines (each failed before its fix): a FIFO
given as an input, a read-only destination when run as root, a picture file name without .png, a city graph
whose blocks or buildings are not polygons, one whose building attributes are not JSON, a layout whose height
holds text, a model whose codec grid is absurd."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
from pathlib import Path

import pytest

from tests.conftest import digest, raw_file
from tests.engine.cli_cases import assert_one_error_line, run_cli, temporaries

#: a small real city (25 blocks): Moscow's centre, as make cities prepares it
SOURCE = "valhalla-history/moscow.osm.pbf"


@pytest.fixture(scope="module")
def prepared(tmp_path_factory) -> Path:
    """The city graph of ``SOURCE``, prepared once for the module."""
    from engine.graph.citygraph import prepare
    from engine.graph.graph_file import write_city_graph
    path = tmp_path_factory.mktemp("battery") / "moscowcentre.gpkg"
    write_city_graph(prepare([raw_file(SOURCE)], name="moscowcentre"), str(path))
    return path


@pytest.fixture()
def city(tmp_path, prepared) -> Path:
    copy = tmp_path / "city.gpkg"
    shutil.copy(prepared, copy)
    return copy


def _edit(path: Path, change) -> None:
    from osgeo import ogr
    dataset = ogr.Open(str(path), 1)
    change(dataset)
    dataset = None


def test_a_fifo_as_input_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "city.gpkg"
    os.mkfifo(fifo)
    try:
        result = run_cli("codec-eval", fifo, "--quiet", timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("codec-eval waited on a FIFO given as the city graph")
    assert_one_error_line(result, 2, "not a regular file")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_fifo_as_model_is_refused(city, tmp_path):
    fifo = tmp_path / "model.pt"
    os.mkfifo(fifo)
    try:
        result = run_cli("bvae-eval", city, "--model", fifo, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("bvae-eval waited on a FIFO given as the model")
    assert_one_error_line(result, 2, "not a regular file")


def test_a_file_without_write_permission_is_not_replaced_even_by_root(city, tmp_path):
    target = tmp_path / "metrics.json"
    target.write_text("keep me")
    target.chmod(0o444)
    before = digest(str(target))
    result = run_cli("codec-eval", city, "--quiet", "--json", target)
    assert_one_error_line(result, 2, "read-only")
    assert digest(str(target)) == before
    assert not temporaries(tmp_path)


@pytest.mark.parametrize("name", ["picture.txt", "picture"])
def test_a_picture_name_without_png_still_gets_a_png(city, tmp_path, name):
    """--png writes a PNG whatever the name's extension (as plot -o does); matplotlib refused a name it could
    not read a format from (an 'unexpected ValueError', exit 1)."""
    result = run_cli("codec-eval", city, "--quiet", "--png", tmp_path / name)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not temporaries(tmp_path)


def test_a_layout_whose_height_holds_text_is_refused(city, tmp_path):
    """evaluate read a text height of a layout as 0 m."""
    layout = tmp_path / "layout.gpkg"
    assert run_cli("generate", city, "-o", layout, "--steps", "2", "--quiet").returncode == 0

    def text_height(dataset):
        dataset.ExecuteSQL("UPDATE buildings SET height = 'abc' WHERE fid = (SELECT MIN(fid) FROM buildings)")
    _edit(layout, text_height)
    result = run_cli("evaluate", "--real", city, "--generated", layout)
    assert_one_error_line(result, 2, "holds the text 'abc'")


def test_a_model_whose_codec_grid_is_absurd_is_refused(tmp_path):
    """A block VAE file whose codec asks for 10^7 rows was loaded and grew past 12 GB."""
    import json
    import torch
    from engine.common.errors import InputError
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    payload = torch.load(shipped_model("bvae.pt"), weights_only=True)
    payload["codec"] = json.dumps({**json.loads(payload["codec"]), "rows": 10 ** 7})
    path = tmp_path / "absurd.pt"
    torch.save(payload, path)
    with pytest.raises(InputError, match="rows = 10000000"):
        load_model(str(path))


def _first_block_to_point(dataset):
    layer = dataset.GetLayerByName("blocks")
    feature = layer.GetNextFeature()
    feature.SetGeometry(feature.GetGeometryRef().Centroid())
    layer.SetFeature(feature)


def _first_building_empty(dataset):
    from osgeo import ogr
    layer = dataset.GetLayerByName("buildings")
    feature = layer.GetNextFeature()
    feature.SetGeometry(ogr.Geometry(ogr.wkbPolygon))
    layer.SetFeature(feature)


@pytest.mark.parametrize("change, match", [(_first_block_to_point, "not a polygon"),
                                           (_first_building_empty, "empty")])
def test_a_city_graph_with_a_geometry_that_is_no_polygon_is_refused(city, change, match):
    _edit(city, change)
    before = digest(str(city))
    result = run_cli("codec-eval", city, "--quiet")
    assert_one_error_line(result, 2, match)
    assert digest(str(city)) == before


def test_a_city_graph_whose_building_attributes_are_not_json_is_refused(city):
    _edit(city, lambda d: d.ExecuteSQL("UPDATE buildings SET attributes = '{not json' WHERE fid = 1"))
    result = run_cli("codec-eval", city, "--quiet")
    assert_one_error_line(result, 2, "attributes")


def test_a_city_graph_without_blocks_is_refused(city):
    _edit(city, lambda d: [d.ExecuteSQL(f"DELETE FROM {t}") for t in ("blocks", "buildings", "block_edges")])
    result = run_cli("codec-eval", city, "--quiet")
    assert_one_error_line(result, 2, "no block")


def test_a_style_block_id_too_large_for_an_integer_is_one_error_line(city, tmp_path):
    result = run_cli("generate", city, "-o", tmp_path / "out.gpkg", "--style-from", city, "--style-blocks",
                     str(2 ** 70), "--quiet")
    assert_one_error_line(result, 2, "block ids")
    assert not (tmp_path / "out.gpkg").exists()


@pytest.mark.parametrize("suffix", ["|||layername=", "|layerid=1"])
def test_a_source_option_that_is_not_understood_is_refused_not_ignored(city, tmp_path, suffix):
    result = run_cli("prepare", f"{city}{suffix}", "-o", tmp_path / "out.gpkg", "--quiet")
    assert_one_error_line(result, 2, "layer")
    assert not (tmp_path / "out.gpkg").exists()
