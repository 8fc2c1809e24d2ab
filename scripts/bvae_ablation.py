"""The BVAE ablation under one small budget, as a markdown table: the backbone (GAT / GCN / GraphSAGE) and
how the latent meets the slots (slot-wise or pooled readout).

Usage: OPENBLAS_CORETYPE=SkylakeX /usr/bin/python3 scripts/bvae_ablation.py [--city out/cities/queens.gpkg]
       [--epochs 25]
Each variant trains on the city's training cells with the same seed and settings and is scored on its test
cells (the dimq_l20 row of bvae-eval). A relative comparison, far smaller than the shipped model's training.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct")


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.bvae import BVAEConfig
    from engine.bvae_data import encode_graphs
    from engine.bvae_eval import evaluate_bvae
    from engine.citygraph import read_city_graph
    from engine.train_bvae import TrainConfig, load_model, train_bvae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default=str(ROOT / "out" / "cities" / "queens.gpkg"))
    parser.add_argument("--epochs", type=int, default=25)
    args = parser.parse_args()
    graph = read_city_graph(args.city)
    arrays = encode_graphs([graph])
    print("| backbone | readout | " + " | ".join(KEYS) + " | train s |")
    print("|---" * (len(KEYS) + 3) + "|")
    for layer, readout in (("gat", "slotwise"), ("gcn", "slotwise"), ("sage", "slotwise"), ("gat", "pooled")):
        with tempfile.TemporaryDirectory() as folder:
            path = f"{folder}/model.pt"
            meta = train_bvae(arrays, path, BVAEConfig(layer=layer, readout=readout), TrainConfig(epochs=args.epochs))
            row = evaluate_bvae(load_model(path), [graph], train_arrays=arrays, levels=(20,), vq_epochs=0)["dimq_l20"]
        print(f"| {layer} | {readout} | " + " | ".join(f"{row[k]:.2f}" for k in KEYS) + f" | {meta['seconds']:.0f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
