"""Model files, checkpoints and block caches (issue 23): a full disk while one is written is one ``error:`` line
and exit 2 with nothing left behind (torch's own writer aborted the whole process, exit 134); a damaged block
cache given to ``train-bvae --dataset`` is no traceback."""

from __future__ import annotations

import builtins
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from shapely.geometry import box

from engine import cli
from engine.common import model_file
from engine.common.errors import InputError
from tests.conftest import ROOT, digest
from tests.engine.cli_cases import assert_one_error_line, temporaries
from tests.engine.vectors import grid_roads, write_layer

#: a tiny block VAE, one epoch: the options of every training run here
TINY = ["--epochs", "1", "--batch", "1", "--hidden", "16", "--heads", "2", "--depth", "1", "--latent", "8",
        "--threads", "1", "--quiet"]


@pytest.fixture(scope="module")
def city(tmp_path_factory) -> Path:
    """A 3 x 3 block grid with three houses a block, as 'prepare' writes it."""
    from engine.graph.citygraph import prepare
    from engine.graph.graph_file import write_city_graph
    folder = tmp_path_factory.mktemp("saving")
    roads = write_layer(str(folder / "roads.gpkg"), grid_roads())
    houses = [b for i in range(3) for j in range(3) for b in (
        box(600000 + 100 * i + 10, 4500000 + 100 * j + 10, 600000 + 100 * i + 30, 4500000 + 100 * j + 40),
        box(600000 + 100 * i + 50, 4500000 + 100 * j + 10, 600000 + 100 * i + 80, 4500000 + 100 * j + 30))]
    buildings = write_layer(str(folder / "houses.gpkg"), houses, fields={"height": ["9"] * len(houses)})
    path = folder / "city.gpkg"
    write_city_graph(prepare([roads, buildings], name="grid"), str(path))
    return path


@pytest.fixture
def full_disk(monkeypatch):
    """Every file the model writer opens is /dev/full: each write fails with ENOSPC, as on a full disk."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    real_open = builtins.open
    monkeypatch.setattr(model_file, "open", lambda path, mode="r", *args, **kwargs: real_open("/dev/full", mode),
                        raising=False)


def test_a_full_disk_while_a_model_is_saved_is_an_input_error(tmp_path, full_disk):
    target = tmp_path / "model.pt"
    target.write_bytes(b"the previous complete model")
    with pytest.raises(InputError, match="model.pt: could not be written .No space left on device"):
        model_file.save_payload(str(target), {"format": "test/1", "weights": torch.zeros(100_000)})
    with pytest.raises(InputError, match="run.ckpt: could not be written .No space left on device"):
        model_file.save_checkpoint(str(tmp_path / "run.ckpt"), {"model": {"w": torch.ones(10)}, "step": 3})
    assert target.read_bytes() == b"the previous complete model"
    assert os.listdir(tmp_path) == ["model.pt"]


def test_a_saved_model_reads_back_as_written(tmp_path):
    """The in-memory serialisation writes the file torch.load reads (weights_only)."""
    state = {"model": {"w": torch.arange(6.0).reshape(2, 3)}, "optimiser": {"lr": 0.001, "betas": (0.9, 0.99)}}
    model_file.save_checkpoint(str(tmp_path / "run.ckpt"), state)
    again = model_file.load_checkpoint(str(tmp_path / "run.ckpt"))
    assert torch.equal(again["model"]["w"], state["model"]["w"]) and again["optimiser"] == state["optimiser"]


def test_train_bvae_on_a_full_disk_is_one_error_line(city, tmp_path, full_disk, capsys):
    out = tmp_path / "bvae.pt"
    before = digest(str(city))
    status = cli.main(["train-bvae", str(city), "-o", str(out), *TINY])
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert status == 2 and len(errors) == 1 and "No space left on device" in errors[0], errors
    assert os.listdir(tmp_path) == [] and digest(str(city)) == before


def _train(city: Path, out: Path, cache: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "engine", "train-bvae", str(city), "-o", str(out), "--dataset",
                           str(cache), *TINY], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_a_truncated_block_cache_is_encoded_again(city, tmp_path):
    """--dataset is a cache the run makes when missing: a truncated one (a run killed while copying it) is no
    traceback; the blocks are encoded again and the cache replaced by a whole one."""
    from engine.models.bvae_data import BlockArrays
    cache = tmp_path / "blocks.npz"
    first = _train(city, tmp_path / "first.pt", cache)
    assert first.returncode == 0, first.stderr
    whole = BlockArrays.load(str(cache))
    data = cache.read_bytes()
    cache.write_bytes(data[:len(data) // 2])
    result = _train(city, tmp_path / "second.pt", cache)
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    again = BlockArrays.load(str(cache))
    assert again.cities == whole.cities and (again.slots == whole.slots).all()
    from engine.models.bvae_model import load_model
    load_model(str(tmp_path / "second.pt"))                # a whole, valid model file
    assert temporaries(tmp_path) == []


def test_a_block_cache_with_damaged_compressed_data_is_no_engine_failure(city, tmp_path):
    cache = tmp_path / "blocks.npz"
    assert _train(city, tmp_path / "first.pt", cache).returncode == 0
    data = bytearray(cache.read_bytes())
    data[60] ^= 0xFF                        # inside the first member's deflate stream: zlib.error, not a CRC
    cache.write_bytes(bytes(data))
    result = _train(city, tmp_path / "second.pt", cache)
    assert result.returncode in (0, 2) and "unexpected" not in result.stderr, result.stderr
    if result.returncode == 2:
        assert_one_error_line(result, 2)
