"""How sure the held-out cells can make the acceptance's comparisons: the code pool (the default
``generate``) against ``copy`` on WD-CO and WD-5D, with a paired bootstrap over the scored blocks.

Usage: /usr/bin/python3 scripts/paired_bootstrap.py [--split test|val] [--cities liechtenstein queens]
       [--fractions 0 0.5] [--seeds 0 1 2] [--resamples 400]   (shipped models, city graphs from make cities)

For each seed both methods generate the whole city (the same priors), decoded as ``make heldout`` decodes
it, and the generated blocks of the cells that are known in the real city are scored as ``evaluate`` scores
them (``wd_co``, ``wd_5d``). Each resample draws the scored blocks with replacement, the same blocks for both
methods and the real city; the table gives each metric's mean over the seeds for both methods, the 2.5 / 50
/ 97.5 percentiles of pool - copy over every seed's resamples, and the share of resamples where the pool is
the closer.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Dict, List

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
METHODS = ("gmae", "copy")


def block_layouts(graph, layout, blocks: np.ndarray, generated: bool) -> List:
    """The ``evaluate`` layouts (block frame units) of ``blocks``: the real ones, or ``layout``'s."""
    from engine.evaluate import block_layout
    if not generated:
        return [block_layout(graph.blocks[b], [graph.buildings[i] for i in graph.buildings_of(b)],
                             graph.heights[graph.buildings_of(b)]) for b in blocks]
    by_block: Dict[int, list] = {}
    for footprint, block, height in zip(layout.footprints, layout.block, layout.height):
        by_block.setdefault(int(block), []).append((footprint, height))
    return [block_layout(graph.blocks[b], [f for f, _ in by_block.get(int(b), [])],
                         np.array([h for _, h in by_block.get(int(b), [])])) for b in blocks]


def distances(real: List, generated: List) -> np.ndarray:
    """(WD-CO, WD-5D) of generated against real layouts of the same blocks."""
    from scipy.stats import wasserstein_distance
    from engine.evaluate import wd_5d
    return np.array([wasserstein_distance([len(r.values) for r in real], [len(g.values) for g in generated]),
                     wd_5d(real, generated)])


def main() -> int:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    from heldout_eval import city_cells, print_header, with_neighbours
    from engine.layout import complete_city
    from engine.resources import shipped_model
    from engine.runtime import use_threads
    from engine.train_bvae import load_model
    from engine.train_gmae import load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=("test", "val"), default="test")
    parser.add_argument("--cities", nargs="+", default=["liechtenstein", "queens"])
    parser.add_argument("--fractions", nargs="+", type=float, default=[0.0, 0.5])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--resamples", type=int, default=400)
    args = parser.parse_args()
    use_threads(1)
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    print_header(["city", "cells", "F", "blocks scored"]
                 + [text for metric in ("WD-CO", "WD-5D")
                    for text in (f"{metric} pool / copy", "pool - copy, 2.5 / 50 / 97.5 %", "pool closer")])
    for city in args.cities:
        graph, cells = city_cells(city, args.split)
        for fraction in args.fractions:
            means, differences, scored = [], [], []
            for seed in args.seeds:
                layouts = {method: complete_city(graph, bvae, gmae, keep_existing=False, prior_fraction=fraction,
                                                 seed=seed, method=method, decode=with_neighbours(graph, cells))
                           for method in METHODS}
                blocks = np.array([b for b in layouts["gmae"].generated_blocks if cells[b] and graph.known[b]],
                                  dtype=np.int64)
                real = block_layouts(graph, None, blocks, False)
                made = {m: block_layouts(graph, layouts[m], blocks, True) for m in METHODS}
                means.append([distances(real, made[m]) for m in METHODS])                  # (method, metric)
                scored.append(len(blocks))
                rng = np.random.default_rng(seed)
                for _ in range(args.resamples):
                    i = rng.integers(0, len(blocks), len(blocks))
                    pick = [real[k] for k in i]
                    differences.append(distances(pick, [made["gmae"][k] for k in i])
                                       - distances(pick, [made["copy"][k] for k in i]))
            means, differences = np.mean(means, 0), np.array(differences)
            cells_text = []
            for metric, digits in ((0, 2), (1, 4)):
                low, mid, high = np.percentile(differences[:, metric], [2.5, 50, 97.5])
                cells_text.append(f"{means[0, metric]:.{digits}f} / {means[1, metric]:.{digits}f} "
                                  f"| {low:+.{digits}f} / {mid:+.{digits}f} / {high:+.{digits}f} "
                                  f"| {np.mean(differences[:, metric] < 0):.2f}")
            print(f"| {city} | {args.split} | {fraction:g} | {np.mean(scored):.0f} | " + " | ".join(cells_text) + " |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
