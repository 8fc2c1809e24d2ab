"""Where a block VAE's reconstruction error comes from, on one city: the Tab. 2 rows on the training and the
test cells (does it fit what it learned from?), and how much of the position error sits in grid rows whose
decoded building count differs from the real one (with packed columns a wrong count shifts every nominal
place of the row).

Usage: /usr/bin/python3 studies/bvae_diagnose.py [--model resources/models/bvae.pt] [--city out/cities/queens.gpkg]

The table it reproduces: docs/bvae.md, "What limits the codes (version 0.4.0)".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct")


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.models.bvae_data import TEST, TRAIN, encode_graphs
    from engine.models.bvae_model import decode_latents
    from engine.evaluation.bvae_eval import evaluate_bvae
    from engine.graph.graph_file import read_city_graph
    from engine.footprints.codec import F, block_frame
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import encode_all, load_model
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=shipped_model("bvae.pt"))
    parser.add_argument("--city", default=str(ROOT / "out" / "cities" / "queens.gpkg"))
    args = parser.parse_args()
    graph, loaded = read_city_graph(args.city), load_model(args.model)
    rows, cols = loaded.codec.rows, loaded.codec.cols
    arrays = encode_graphs([graph], loaded.codec, seed=0)
    print("| cells | row | " + " | ".join(KEYS) + " | rows with a wrong count | pos_x error m, right / wrong count |")
    print("|---" * (len(KEYS) + 4) + "|")
    for split, name in ((TRAIN, "train"), (TEST, "test")):
        table = evaluate_bvae(loaded, [graph], levels=(loaded.dimq.levels,), kmeans_k=2, vq_epochs=0, split=split)
        index = np.flatnonzero((arrays.split == split) & (arrays.slots[..., 0].sum(1) > 0))
        mu, _ = encode_all(loaded.model, arrays, index, loaded.norm, loaded.codec)
        real, decoded = arrays.slots[index], decode_latents(loaded, arrays, index, mu)
        real_n = real[..., F["exists"]].reshape(-1, rows, cols).sum(-1)
        decoded_n = (decoded[..., F["exists"]] > 0.5).reshape(-1, rows, cols).sum(-1)
        occupied = real_n > 0
        wrong = np.repeat(real_n != decoded_n, cols, axis=-1).reshape(len(index), -1)
        both = (real[..., F["exists"]] > 0.5) & (decoded[..., F["exists"]] > 0.5)
        length = np.array([block_frame(graph.blocks[int(arrays.block[i])], loaded.codec).axis.length for i in index])
        metres = np.abs(decoded[..., F["pos_x"]] - real[..., F["pos_x"]]) * length[:, None] / 2.0
        share = f"{int((occupied & (real_n != decoded_n)).sum())} of {int(occupied.sum())}"
        split_error = f"{metres[both & ~wrong].mean():.1f} / {metres[both & wrong].mean():.1f}"
        for row in ("bvae", f"dimq_l{loaded.dimq.levels}"):
            print(f"| {name} | {row} | " + " | ".join(f"{table[row][k]:.2f}" for k in KEYS)
                  + (f" | {share} | {split_error} |" if row == "bvae" else " | | |"), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
