"""How sure the held-out cells can make the acceptance's comparisons: two methods of ``make heldout`` (by
default the code pool, ``generate``'s default, against ``copy``) on |CTS|, WD-CO and WD-5D, with a paired
bootstrap over the scored blocks.

Usage: /usr/bin/python3 scripts/paired_bootstrap.py [--pair gmae_pool copy] [--split test|val]
       [--cities liechtenstein queens] [--fractions 0 0.5] [--seeds 0 1 2] [--resamples 400]
       [--resample blocks|cells]   (shipped models, city graphs from make cities)

For each seed both methods generate the whole city (the same priors) as ``make heldout`` does, and the
generated blocks of the cells that are known in the real city are scored as ``evaluate`` scores them. Each
resample draws the scored blocks with replacement, the same blocks for both methods and the real city
(|CTS| from the drawn blocks' own CT terms, each block's mean LayoutSim with its neighbours); the table gives
each metric's mean over the seeds for both methods, the 2.5 / 50 / 97.5 percentiles of first − second over
every seed's resamples, and the share of resamples where the first is the better (the lower). With
``--resample cells`` whole 1 km split cells are drawn instead of blocks (neighbouring blocks are not
independent: the cells are the sample the split drew, 4 to 21 per city and split here).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
METRICS = (("|CTS|", 3), ("WD-CO", 2), ("WD-5D", 4))


def block_terms(graph, layout, blocks: np.ndarray):
    """What each scored block adds to the metrics: its CT_gen - CT_real term (NaN without a known
    neighbour), its generated and real layouts."""
    from engine.evaluate import block_contexts, buildings_by_block, known_layouts
    real, made = known_layouts(graph, buildings_by_block(zip(layout.footprints, layout.block, layout.height)))
    terms = block_contexts(made, blocks, graph.edges) - block_contexts(real, blocks, graph.edges)
    return terms, [made[b] for b in blocks], [real[b] for b in blocks]


def metrics(terms: np.ndarray, made: List, real: List) -> np.ndarray:
    """(|CTS|, WD-CO, WD-5D) of the blocks given."""
    from scipy.stats import wasserstein_distance
    from engine.evaluate import wd_5d
    cts = abs(float(np.nanmean(terms))) if np.isfinite(terms).any() else 0.0
    return np.array([cts, wasserstein_distance([len(r.values) for r in real], [len(g.values) for g in made]),
                     wd_5d(real, made)])


def main() -> int:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    from heldout_eval import METHODS, city_cells, heldout_layout, print_header
    from engine.bvae_data import split_cells
    from engine.resources import shipped_model
    from engine.runtime import use_threads
    from engine.train_bvae import load_model
    from engine.train_gmae import load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pair", nargs=2, default=["gmae_pool", "copy"], choices=sorted(METHODS))
    parser.add_argument("--split", choices=("test", "val"), default="test")
    parser.add_argument("--cities", nargs="+", default=["liechtenstein", "queens"])
    parser.add_argument("--fractions", nargs="+", type=float, default=[0.0, 0.5])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--resamples", type=int, default=400)
    parser.add_argument("--resample", choices=("blocks", "cells"), default="blocks",
                        help="draw scored blocks, or whole split cells of them (default %(default)s)")
    args = parser.parse_args()
    use_threads(1)
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    first, second = args.pair
    print_header(["city", "cells", "F", "blocks scored"]
                 + [text for metric, _ in METRICS
                    for text in (f"{metric} {first} / {second}", f"{first} - {second}, 2.5 / 50 / 97.5 %",
                                 f"{first} better")])
    for city in args.cities:
        graph, cells = city_cells(city, args.split)
        for fraction in args.fractions:
            means, differences, scored = [], [], []
            for seed in args.seeds:
                layouts = [heldout_layout(graph, bvae, gmae, fraction, seed, method, cells) for method in args.pair]
                blocks = np.array([b for b in layouts[0].generated_blocks if cells[b] and graph.known[b]],
                                  dtype=np.int64)
                terms = [block_terms(graph, layout, blocks) for layout in layouts]
                means.append([metrics(*t) for t in terms])                                 # (method, metric)
                scored.append(len(blocks))
                rng = np.random.default_rng(seed)
                groups = (split_cells(graph.centroids[blocks]) if args.resample == "cells"
                          else np.arange(len(blocks)))
                members = [np.flatnonzero(groups == g) for g in range(groups.max() + 1)]
                for _ in range(args.resamples):
                    i = np.concatenate([members[g] for g in rng.integers(0, len(members), len(members))])
                    a, b = ([c, [m[k] for k in i], [r[k] for k in i]] for c, m, r in terms)
                    differences.append(metrics(a[0][i], *a[1:]) - metrics(b[0][i], *b[1:]))
            means, differences = np.mean(means, 0), np.array(differences)
            cells_text = []
            for k, (_, digits) in enumerate(METRICS):
                low, mid, high = np.percentile(differences[:, k], [2.5, 50, 97.5])
                cells_text.append(f"{means[0, k]:.{digits}f} / {means[1, k]:.{digits}f} "
                                  f"| {low:+.{digits}f} / {mid:+.{digits}f} / {high:+.{digits}f} "
                                  f"| {np.mean(differences[:, k] < 0):.2f}")
            print(f"| {city} | {args.split} | {fraction:g} | {np.mean(scored):.0f} | " + " | ".join(cells_text) + " |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
