"""How much the GMAE's choice among the code pool's candidates knows: on validation communities, each masked
block's own code is set among the codes of its K - 1 shape-nearest training blocks (the pool that generation
chooses from), and ``generate.pick_from_pool`` (the shipped scoring) picks one. Chance is 1 / K.

Usage: /usr/bin/python3 studies/pool_choice.py [--candidates 2 4 8] [--batches 25] [--seed 7]
       (shipped models, city graphs from make cities)

"with context": the block's 500 m community, 55 % of its validation blocks masked (as for the validation
loss); "shape alone": the same blocks with every edge removed. The own code is the last candidate, so a tie never favours it.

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
    import torch
    from engine.models.bvae_data import VAL
    from engine.graph.graph_file import read_city_graph
    from engine.generation.generate import CodePool, pick_from_pool
    from engine.models.graph_layers import TableNeighbours
    from engine.generation.layout import nearest_rows
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_batches import batch_of_communities
    from engine.models.gmae_model import city_codes, graph_tensors, load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", nargs="+", type=int, default=[2, 4, 8])
    parser.add_argument("--batches", type=int, default=25, help="batches of 16 communities")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(2)
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    gmae.train(False)
    cities = [city_codes(read_city_graph(str(ROOT / "out" / "cities" / f"{c}.gpkg")), bvae)
              for c in gmae.meta["cities"]]
    rng = np.random.default_rng(args.seed)
    hits = {(k, context): 0 for k in args.candidates for context in (True, False)}
    targets = 0
    for _ in range(args.batches):
        batch = batch_of_communities(cities, rng, 16, 500.0, VAL, fixed_ratio=0.55)
        t = np.flatnonzero(batch["targets"].numpy())
        own = batch["q"].numpy()[t]
        alone = graph_tensors(batch["q"].numpy(), batch["masked"].numpy(), batch["s"].numpy(), [],
                              np.zeros((len(batch["q"]), 2)))
        with torch.inference_mode():
            features = {context: gmae.encode(batch["q"], batch["masked"], batch["s"],
                                             TableNeighbours(graph["table"], graph["mask"]), graph["distance"])
                        for context, graph in ((True, batch), (False, alone))}
        for k in args.candidates:
            options = np.zeros((len(batch["q"]), k), dtype=np.int64)
            options[t, :k - 1] = nearest_rows(batch["s"].numpy()[t], gmae.bank.s, k - 1)
            options[t, k - 1] = len(gmae.bank.q) + np.arange(len(t))
            pool = CodePool(np.concatenate([gmae.bank.q, own]), options)
            for context in features:
                picked, _ = pick_from_pool(gmae, features[context], t, pool, 1.0)
                hits[k, context] += int((picked == own).all(1).sum())
        targets += len(t)
    print(f"{targets} masked validation blocks\n")
    print("| candidates K | chance | own code picked, with context | own code picked, shape alone |")
    print("|---|---|---|---|")
    for k in args.candidates:
        print(f"| {k} | {1 / k:.3f} | {hits[k, True] / targets:.3f} | {hits[k, False] / targets:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
