"""The BVAE ablation under one small budget, as a markdown table: the backbone (GAT / GCN / GraphSAGE), how
the latent meets the slots (slot-wise or pooled readout), and the settings that might limit the codes (the
existence weight, KL weight, latent size, dropout and weight decay, a row-count head, the codec's spread
columns, the width of the encoder's readout, mu regressed onto refined codes in training).

Usage: OPENBLAS_CORETYPE=SkylakeX /usr/bin/python3 studies/bvae_ablation.py [--city out/cities/queens.gpkg]
       [--epochs 25] [--only NAME ...] [--threads 2] [--refine-steps K] [--keep DIR] [--seed S]
Each variant trains on the city's training cells with the same seed (``--seed``: the weights' and
sampling's; the split is always seed 0's) and settings and is scored on its test
cells (the bvae row: the continuous mu; the dimq_l20 row: the shipped codebook's way of decoding;
dimq_l20_tidied: its footprints as generation writes them; with --refine-steps also bvae_refined and
dimq_l20_refined, mu refined through the decoder). A relative comparison, far smaller than the shipped
model's training.

The table it reproduces: docs/bvae.md, "Design choices and why" (backbone, readout, existence weight) and "Tried and not kept".
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct")
#: name -> (BVAEConfig, TrainConfig, CodecConfig changes) from the defaults; the codec's spread columns give
#: each building the column nearest its position along the axis, so a building more or less in a row moves no
#: other one
SPREAD = {"columns": "spread"}
VARIANTS = {
    "gat": ({}, {}, {}),
    "gcn": ({"layer": "gcn"}, {}, {}),
    "sage": ({"layer": "sage"}, {}, {}),
    "gat-pooled": ({"readout": "pooled"}, {}, {}),
    **{f"exists-{w}": ({"w_exists": float(w)}, {}, {}) for w in (8, 16, 64)},
    "kl-1e-4": ({"w_kl": 1e-4}, {}, {}),
    "latent-512": ({"latent": 512}, {}, {}),
    "dropout-wd": ({"dropout": 0.2}, {"weight_decay": 0.05}, {}),
    "row-counts": ({"row_counts": True}, {}, {}),
    "spread-columns": ({}, {}, SPREAD),
    **{f"spread-exists-{w}": ({"w_exists": float(w)}, {}, SPREAD) for w in (4, 32, 64, 128, 256)},
    **{f"drop-{p}": ({}, {"drop": p / 100}, {}) for p in (5, 10, 20)},
    "share-head": ({"share_head": True}, {}, {}),
    "share-count-heads": ({"share_head": True, "block_count": True}, {}, {}),
    "readout-1024": ({"readout_width": 1024}, {}, {}),
    "refine-train-3": ({}, {"refine_steps": 3}, {}),
}
DEFAULT = ("gat", "gcn", "sage", "gat-pooled")


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.models.bvae import BVAEConfig
    from engine.models.bvae_data import encode_graphs
    from engine.evaluation.bvae_eval import evaluate_bvae
    from engine.graph.graph_file import read_city_graph
    from engine.footprints.codec import CodecConfig
    from engine.training.train_bvae import TrainConfig, train_bvae
    from engine.models.bvae_model import load_model
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default=str(ROOT / "out" / "cities" / "queens.gpkg"))
    parser.add_argument("--epochs", type=int, default=25)
    parser.add_argument("--threads", type=int, default=TrainConfig.threads)
    parser.add_argument("--only", nargs="+", choices=sorted(VARIANTS), default=list(DEFAULT),
                        help="variants to train (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=TrainConfig.seed, help="training seed (default %(default)s)")
    parser.add_argument("--keep", metavar="DIR", help="keep each variant's model as DIR/VARIANT.pt")
    parser.add_argument("--refine-steps", type=int, default=0,
                        help="also the rows of mu refined by this many steps through the decoder (default: none)")
    args = parser.parse_args()
    if args.keep:
        os.makedirs(args.keep, exist_ok=True)
    graph = read_city_graph(args.city)
    encoded = {}
    print("| variant | row | " + " | ".join(KEYS) + " | train s |")
    print("|---" * (len(KEYS) + 3) + "|")
    for name in args.only:
        model_changes, train_changes, codec_changes = VARIANTS[name]
        codec = CodecConfig(**codec_changes)
        if codec not in encoded:
            encoded[codec] = encode_graphs([graph], codec)
        arrays = encoded[codec]
        with tempfile.TemporaryDirectory() as folder:
            path = f"{args.keep or folder}/{name}.pt"
            meta = train_bvae(arrays, path, BVAEConfig(**model_changes),
                              TrainConfig(epochs=args.epochs, threads=args.threads, seed=args.seed, **train_changes), codec=codec)
            rows = evaluate_bvae(load_model(path), [graph], train_arrays=arrays, levels=(20,), vq_epochs=0,
                                 refine_steps=args.refine_steps)
        # tidied: as generation writes the footprints; refined: how much the encoder leaves to refinement
        for row in [r for r in ("bvae", "dimq_l20", "dimq_l20_tidied", "bvae_refined", "dimq_l20_refined")
                    if r in rows]:
            print(f"| {name} | {row} | " + " | ".join(f"{rows[row][k]:.2f}" for k in KEYS)
                  + f" | {meta['seconds']:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
