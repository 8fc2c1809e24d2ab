"""The block VAE's amortisation gap, as a table: decoded layouts of the encoder's mu against mu refined by
K Adam steps through the frozen decoder (``engine.models.bvae_model.refine_mu``), on a city's test and train blocks.

Usage: /usr/bin/python3 studies/bvae_refine.py [--city out/cities/queens.gpkg] [--model resources/models/bvae.pt]
       [--steps 10 30 50 200] [--train-blocks 200]
Rows: the continuous mu (``bvae``), mu refined by K steps, and the refined mu through DIM-Q with a training
sigma times noise (as generation decodes a code); each with the six reconstruction metrics of ``bvae-eval``
against the real buildings, and the seconds the refinement took.

The table it reproduces: docs/bvae.md, "Design choices and why" (the encoder's mu, not refined codes).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct")


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import torch
    from engine.models.bvae_data import TEST, TRAIN, encode_graphs
    from engine.models.bvae_model import decode_latents
    from engine.evaluation.bvae_eval import layout_metrics
    from engine.graph.graph_file import read_city_graph
    from engine.models.dimq import sigma_noise
    from engine.models.bvae_model import encode_all, load_model, refine_mu
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default=str(ROOT / "out" / "cities" / "queens.gpkg"))
    parser.add_argument("--model", default=str(ROOT / "resources" / "models" / "bvae.pt"))
    parser.add_argument("--steps", nargs="+", type=int, default=[10, 30, 50, 200])
    parser.add_argument("--train-blocks", type=int, default=200, help="the first N occupied training blocks")
    args = parser.parse_args()
    torch.set_num_threads(2)
    loaded = load_model(args.model)
    graph = read_city_graph(args.city)
    arrays = encode_graphs([graph], loaded.codec, seed=0)
    print("| blocks | row | " + " | ".join(KEYS) + " | refinement s |")
    print("|---" * (len(KEYS) + 3) + "|")
    for split, name in ((TEST, "test"), (TRAIN, "train")):
        index = np.flatnonzero((arrays.split == split) & (arrays.slots[..., 0].sum(1) > 0))
        if split == TRAIN:
            index = index[:args.train_blocks]
        mu, _ = encode_all(loaded.model, arrays, index, loaded.norm, loaded.codec)
        rng = np.random.default_rng(0)
        noise = sigma_noise(loaded.sigma_bank, len(index), rng)

        def row(label: str, z: np.ndarray, seconds: str = "-") -> None:
            metrics = layout_metrics([graph], arrays, index, decode_latents(loaded, arrays, index, z), loaded)
            print(f"| {name} ({len(index)}) | {label} | " + " | ".join(f"{metrics[k]:.2f}" for k in KEYS)
                  + f" | {seconds} |", flush=True)

        row("mu", mu)
        row(f"mu, dimq_l{loaded.dimq.levels}", loaded.dimq.dequantise(loaded.dimq.quantise(mu)) + noise)
        for steps in args.steps:
            started = time.perf_counter()
            refined = refine_mu(loaded.model, arrays, index, mu, loaded.norm, loaded.codec, steps=steps)
            seconds = f"{time.perf_counter() - started:.1f}"
            row(f"refined, {steps} steps", refined, seconds)
            row(f"refined, {steps} steps, dimq_l{loaded.dimq.levels}",
                loaded.dimq.dequantise(loaded.dimq.quantise(refined)) + noise)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
