"""The GMAE ablation in the structure of the paper's Tab. 3, on held-out cells, as a markdown table.

Usage: OPENBLAS_CORETYPE=SkylakeX /usr/bin/python3 studies/gmae_ablation.py [--steps 600] [--seeds 3]
       [--json out/eval/ablation.json]   (``make ablate``)

Every trained variant (backbone GAT / GCN / SAGE, depth 1-4, mask-ratio range) trains on the same cities,
codes (the shipped block VAE), seed and budget, far smaller than the shipped model's; generation variants
(schedule, T = 1 / 12 / 20) use the base variant. Each row: generation from roads alone (F = 0) of Queens
and Liechtenstein, scored on their held-out test cells, mean over seeds.

The table it reproduces: docs/gmae-ablation.md.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCORED = ("queens", "liechtenstein")
KEYS = ("cts", "wd_5d", "wd_co", "overlap_pct", "out_block_pct")
TRAINED = {"base (GAT, D = 3, mask [0.5, 1])": {}, "GCN": {"layer": "gcn"}, "SAGE": {"layer": "sage"},
           "D = 1": {"depth": 1}, "D = 2": {"depth": 2}, "D = 4": {"depth": 4},
           "mask [0, 1]": {"mask_low": 0.0}, "mask [0.75, 1]": {"mask_low": 0.75}}
GENERATION = {"T = 1": (1, "cosine"), "T = 20": (20, "cosine"), "linear, T = 12": (12, "linear"),
              "log, T = 12": (12, "log")}


def main() -> int:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    from engine.models.bvae_data import TEST, block_split
    from engine.graph.graph_file import read_city_graph
    from engine.models.gmae import GMAEConfig
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.training.train_gmae import GMAETrainConfig, train_gmae
    from engine.models.gmae_model import city_codes, load_gmae
    from heldout_eval import score_heldout
    from prepare_cities import TRAINING_CITIES as CITIES
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--json", default=str(ROOT / "out" / "eval" / "ablation.json"))
    args = parser.parse_args()
    bvae = load_model(shipped_model("bvae.pt"))
    graphs = {c: read_city_graph(str(ROOT / "out" / "cities" / f"{c}.gpkg")) for c in CITIES}
    codes = [city_codes(graphs[c], bvae) for c in CITIES]
    tests = {c: block_split(graphs[c]) == TEST for c in SCORED}
    print("| variant | " + " | ".join(f"{c} {k}" for c in SCORED for k in ("|cts|", "wd_5d", "wd_co")) +
          " | best val CE | train s |")
    print("|---" * (2 + 3 * len(SCORED) + 1) + "|")
    results, started = {}, time.monotonic()

    def score(name: str, gmae, steps: int = 12, schedule: str = "cosine", meta=None) -> None:
        row = {}
        for city in SCORED:
            runs = []
            for seed in range(args.seeds):
                runs.append(score_heldout(graphs[city], bvae, gmae, 0.0, seed, "gmae", tests[city], steps=steps,
                                          schedule=schedule))
            row[city] = {k: float(np.mean([r[k] for r in runs])) for k in KEYS}
            row[city]["abs_cts"] = float(np.mean([abs(r["cts"]) for r in runs]))
        row["best_val_ce"] = meta["best_val_ce"] if meta else None
        row["seconds"] = meta["seconds"] if meta else None
        results[name] = row
        cells = [f"{row[c]['abs_cts']:.3f} | {row[c]['wd_5d']:.4f} | {row[c]['wd_co']:.2f}" for c in SCORED]
        extra = f"{meta['best_val_ce']:.3f} | {meta['seconds']:.0f}" if meta else "(base model) | -"
        print(f"| {name} | " + " | ".join(cells) + f" | {extra} |", flush=True)

    with tempfile.TemporaryDirectory() as folder:
        base = None
        for name, change in TRAINED.items():
            model_change = {k: v for k, v in change.items() if k in ("layer", "depth")}
            train_change = {k: v for k, v in change.items() if k not in model_change}
            config = GMAEConfig(dims=bvae.dimq.centres.shape[0], levels=bvae.dimq.levels, **model_change)
            path = os.path.join(folder, "gmae.pt")
            meta = train_gmae(codes, bvae, path, config, GMAETrainConfig(steps=args.steps, eval_every=100,
                                                                          **train_change))
            gmae = load_gmae(path)
            score(name, gmae, meta=meta)
            if base is None:
                base = gmae
        for name, (steps, schedule) in GENERATION.items():
            score(name, base, steps, schedule)
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    with open(args.json, "w", encoding="utf-8") as handle:
        json.dump({"steps": args.steps, "seeds": args.seeds, "results": results,
                   "seconds": round(time.monotonic() - started, 1)}, handle, indent=1)
    print(f"\n{len(results)} rows in {time.monotonic() - started:.0f} s; {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
