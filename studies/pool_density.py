"""Which of its candidates the code pool picks, by building count: generation as ``generate`` runs it (the
default pool, K = 4, tidied), and for every generated block of the held-out cells its K candidates' codes
decoded in its own frame and their buildings counted (existence above the threshold, before tidying).

Usage: /usr/bin/python3 studies/pool_density.py [--cities liechtenstein queens] [--split test|val]
       [--fractions 0 0.5] [--seeds 0 1]   (shipped models, city graphs from make cities)

Columns: the blocks' real building count, what generation wrote, the picked candidate's decoded count, the
candidates' mean / fewest / most, and how often the pick is the candidate with the most buildings (ties
count as the most); chance is about 1 / K.

The table it reproduces: docs/gmae.md, "Tried and not kept" (the diagnoses below its table).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    import engine.generation.generate as generation
    from heldout_eval import city_cells, print_header
    from engine.generation.layout import complete_city, decode_codes
    from engine.generation.options import GenerationOptions
    from engine.common.resources import shipped_model
    from engine.common.runtime import use_threads
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cities", nargs="+", default=["liechtenstein", "queens"])
    parser.add_argument("--split", choices=("test", "val"), default="test")
    parser.add_argument("--fractions", nargs="+", type=float, default=[0.0, 0.5])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    args = parser.parse_args()
    use_threads(1)
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    picked_codes = {}                    # block -> (its candidates' codes (K, D), the index it picked)
    predict = generation.predict

    def recording_predict(model, features, blocks, temperature, generator, pool=None, **kw):
        prediction = predict(model, features, blocks, temperature, generator, pool, **kw)
        if pool is not None:             # a block's last prediction is the one of the step that accepts it
            for b, pick in zip(blocks.tolist(), prediction.pick.tolist()):
                picked_codes[b] = (pool.q[pool.candidates[b]], pick)
        return prediction

    generation.predict = recording_predict
    print_header(["city", "cells", "F", "seed", "blocks", "real", "written", "picked",
                  "candidates mean / fewest / most", "picks the most", "chance"])
    for city in args.cities:
        graph, cells = city_cells(city, args.split)
        for fraction in args.fractions:
            for seed in args.seeds:
                picked_codes.clear()
                layout = complete_city(graph, bvae, gmae,
                                       GenerationOptions(keep_existing=False, fill_open_space=True,
                                                         prior_fraction=fraction, seed=seed),
                                       decode=cells)
                blocks = np.array([b for b in layout.generated_blocks if cells[b] and int(b) in picked_codes])
                codes = np.stack([picked_codes[int(b)][0] for b in blocks])                   # (n, K, D)
                pick = np.array([picked_codes[int(b)][1] for b in blocks])
                k = codes.shape[1]
                _, slots = decode_codes(graph, bvae, np.repeat(blocks, k),
                                        bvae.dimq.dequantise(codes.reshape(-1, codes.shape[-1])))
                counts = (slots[..., 0] > 0.5).sum(1).reshape(len(blocks), k)
                chosen = counts[np.arange(len(blocks)), pick]
                source = np.array(layout.source)
                written = np.bincount(np.array(layout.block)[source == "generated"], minlength=graph.n_blocks)
                print(f"| {city} | {args.split} | {fraction:g} | {seed} | {len(blocks)} "
                      f"| {graph.n_buildings_per_block[blocks].mean():.1f} | {written[blocks].mean():.1f} "
                      f"| {chosen.mean():.1f} | {counts.mean():.1f} / {counts.min(1).mean():.1f} / "
                      f"{counts.max(1).mean():.1f} | {np.mean(chosen == counts.max(1)):.2f} | {1 / k:.2f} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
