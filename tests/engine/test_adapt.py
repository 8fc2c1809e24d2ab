"""Adapting the GMAE to one city (``engine.generation.adapt``) on the demo city (Helsinki) with the shipped models:
deterministic under a seed, the weights of the lowest held-aside loss kept, stopped early, the city's blocks
added to the bank, a file that loads with its block VAE; a city too small and a bad city file refused."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from tests.conftest import ROOT
from tests.engine.test_completion import demo_graph, shipped  # noqa: F401 (fixtures)

QUICK = dict(steps=20, eval_every=5, batch=4, aside_batches=2)


def test_adapting_is_deterministic_keeps_the_best_weights_and_writes_a_paired_file(demo_graph, shipped,  # noqa: F811
                                                                                  tmp_path):
    from engine.generation.adapt import AdaptConfig, adapt_gmae, known_block_count
    from engine.models.gmae_model import load_gmae, save_gmae
    bvae, gmae = shipped
    config = AdaptConfig(seed=3, **QUICK)
    first, record = adapt_gmae(demo_graph, bvae, gmae, config)
    second, again = adapt_gmae(demo_graph, bvae, gmae, config)
    assert all(torch.equal(a, b) for a, b in zip(first.state_dict().values(), second.state_dict().values()))
    assert {k: v for k, v in record.items() if k != "seconds"} == {k: v for k, v in again.items() if k != "seconds"}
    assert record["known_blocks"] == known_block_count(demo_graph) and record["aside_blocks"] > 0
    assert record["aside_ce_after"] == min([record["aside_ce_before"]] + [h["aside_ce"] for h in record["history"]])
    assert len(first.bank.q) == len(gmae.bank.q) + record["known_blocks"]
    assert np.array_equal(first.bank.q[:len(gmae.bank.q)], gmae.bank.q)
    assert any(not torch.equal(a, b) for a, b in zip(first.state_dict().values(), gmae.state_dict().values())) \
        or record["best_step"] == 0
    path = str(tmp_path / "adapted.pt")
    save_gmae(path, first, first.meta, first.bank, first.bvae_sha256)
    loaded = load_gmae(path, bvae=bvae)                       # the pairing check holds
    assert loaded.meta["adapted"]["city"] == demo_graph.name and len(loaded.bank.q) == len(first.bank.q)


def test_adapting_stops_early_when_the_held_aside_loss_stops_falling(demo_graph, shipped):  # noqa: F811
    from engine.generation.adapt import AdaptConfig, adapt_gmae
    bvae, gmae = shipped
    config = AdaptConfig(seed=0, lr=0.05, patience=1, **{**QUICK, "steps": 200})   # a rate that overfits at once
    _, record = adapt_gmae(demo_graph, bvae, gmae, config)
    assert record["steps"] < config.steps
    assert record["aside_ce_after"] <= min(h["aside_ce"] for h in record["history"])


def test_a_city_with_too_few_known_blocks_is_refused_or_skipped(demo_graph, shipped):  # noqa: F811
    from engine.generation.adapt import AdaptConfig, adapt_gmae, adapted_if_enough, known_block_count
    from engine.common.errors import InputError
    bvae, gmae = shipped
    config = AdaptConfig(min_blocks=known_block_count(demo_graph) + 1, **QUICK)
    with pytest.raises(InputError, match="adapting needs at least"):
        adapt_gmae(demo_graph, bvae, gmae, config)
    model, record, line = adapted_if_enough(demo_graph, bvae, gmae, config)
    assert model is gmae and record is None and line.startswith("Not adapted")


def test_the_adapt_command_refuses_a_bad_city_file_with_one_line(tmp_path):
    bad = tmp_path / "city.gpkg"
    bad.write_text("not a GeoPackage")
    out = tmp_path / "adapted.pt"
    run = subprocess.run([sys.executable, "-m", "engine", "adapt", str(bad), "-o", str(out), "--quiet"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 2 and run.stderr.strip().count("\n") == 0 and run.stderr.startswith("error:")
    assert not out.exists()
    same = subprocess.run([sys.executable, "-m", "engine", "adapt", str(bad), "-o", str(bad), "--quiet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert same.returncode == 2 and same.stderr.startswith("error:") and bad.read_text() == "not a GeoPackage"
