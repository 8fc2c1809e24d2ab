"""Training on two processes with torchrun (gloo, cities sharded across ranks) against one process."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import ROOT

TORCHRUN = shutil.which("torchrun") or "/usr/bin/torchrun"
#: Debian's torch 1.13 torchrun fails on Python 3.11 unless both are non-zero (its Std flag parsing skips 0)
TORCHRUN_FLAGS = ["--standalone", "--redirects", "1", "--tee", "1"]


def write_cities(tmp_path, *graphs):
    from engine.graph.graph_file import write_city_graph
    paths = []
    for graph in graphs:
        paths.append(str(tmp_path / f"{graph.name}.gpkg"))
        write_city_graph(graph, paths[-1])
    return paths


def train_both(tmp_path, common):
    """Run the same training command as one process and under torchrun with two; the two model paths."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    one = subprocess.run([sys.executable, *common, "-o", str(tmp_path / "one.pt")], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert one.returncode == 0, one.stderr[-2000:]
    two = subprocess.run([TORCHRUN, *TORCHRUN_FLAGS, "--nproc_per_node", "2", *common, "-o", str(tmp_path / "two.pt")],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert two.returncode == 0, two.stdout[-2000:] + two.stderr[-2000:]
    return str(tmp_path / "one.pt"), str(tmp_path / "two.pt")


@pytest.mark.skipif(not os.path.exists(TORCHRUN), reason="torchrun comes with python3-torch")
def test_two_process_gmae_training_matches_one_process(tmp_path, tiny_models, queens_window_graph, helsinki_graph):
    from engine.models.gmae_model import load_gmae
    bvae_path = tiny_models[4] / "bvae.pt"
    cities = write_cities(tmp_path, queens_window_graph, helsinki_graph)
    common = ["-m", "engine", "train-gmae", *cities, "--bvae", str(bvae_path), "--steps", "40", "--batch", "4",
              "--eval-every", "20", "--threads", "1", "--quiet"]
    one, two = train_both(tmp_path, common)
    single, double = load_gmae(one), load_gmae(two)
    assert double.meta["processes"] == 2 and double.meta["cities"] == [queens_window_graph.name, "helsinki"]
    assert len(double.bank.s) == len(single.bank.s)            # rank 0 gathered both shards' training codes
    assert sorted(map(tuple, double.bank.q.tolist())) == sorted(map(tuple, single.bank.q.tolist()))
    # the same data and budget: both models score alike on the same held-out batches of both cities
    import math
    import torch
    from engine.models.bvae_data import VAL
    from engine.models.gmae_batches import batch_of_communities, masked_loss
    from engine.models.gmae_model import city_codes
    from engine.models.bvae_model import load_model
    bvae = load_model(str(bvae_path))
    codes = [city_codes(g, bvae) for g in (queens_window_graph, helsinki_graph)]
    rng = np.random.default_rng(7)
    batches = [batch_of_communities(codes, rng, 6, 500.0, VAL, fixed_ratio=0.55) for _ in range(8)]
    with torch.no_grad():
        losses = [float(np.mean([float(masked_loss(m, b)) for b in batches])) for m in (single, double)]
    assert abs(losses[0] - losses[1]) < 0.05 * math.log(20), losses


@pytest.mark.skipif(not os.path.exists(TORCHRUN), reason="torchrun comes with python3-torch")
def test_two_process_bvae_training_matches_one_process(tmp_path, queens_window_graph, helsinki_graph):
    from engine.models.bvae_model import load_model
    cities = write_cities(tmp_path, queens_window_graph, helsinki_graph)
    common = ["-m", "engine", "train-bvae", *cities, "--epochs", "3", "--batch", "32", "--hidden", "16", "--heads",
              "2", "--depth", "1", "--latent", "8", "--threads", "1", "--exists-weight", "24", "--quiet",
              "--dataset", str(tmp_path / "b.npz")]
    one, two = train_both(tmp_path, common)
    single, double = load_model(one), load_model(two)
    assert double.meta["processes"] == 2 and single.meta["processes"] == 1
    assert single.model.config.w_exists == double.model.config.w_exists == 24.0
    assert double.meta["train_blocks"] == single.meta["train_blocks"]
    # the same validation blocks, data and budget: the validation losses agree within the run's noise
    a, b = single.meta["best_val_total"], double.meta["best_val_total"]
    assert abs(a - b) < 0.15 * max(a, b), (a, b)
