"""The schedule's ranking noise and sampling temperature against |CTS| and WD-CO (held-out cells, F = 0).

Usage: /usr/bin/python3 studies/choice_noise.py [--cities queens liechtenstein] [--seeds 3]
       [--settings 0:1 1:1 3:1 10:1 3:1.3 3:1.7 3:2.5]   (NOISE:TEMPERATURE pairs; shipped models)
       [--split test|val] [--codes-from bins|pool] [--tidy]
Defaults: the held-out test cells, COHO's drawn bins, untidied output (the first study's settings); choose
settings with --split val.

The table it reproduces: docs/gmae.md, "Design choices and why" (ranking noise 3) and "Tried and not kept" (sampling temperature).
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
    from engine.models.bvae_data import TEST, VAL, block_split
    from engine.graph.graph_file import read_city_graph
    from engine.evaluation.evaluate import evaluate_layout
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cities", nargs="+", default=["queens", "liechtenstein"])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--settings", nargs="+", default=["0:1", "1:1", "3:1", "10:1", "3:1.3", "3:1.7", "3:2.5"])
    parser.add_argument("--split", choices=("test", "val"), default="test", help="cells to score")
    parser.add_argument("--codes-from", choices=("bins", "pool"), default="bins")
    parser.add_argument("--tidy", action="store_true", help="score the output as generate writes it")
    args = parser.parse_args()
    torch.set_num_threads(2)
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    print("| city | choice noise | temperature | abs CTS | CTS per seed | WD-5D | WD-CO |")
    print("|---|---|---|---|---|---|---|")
    for city in args.cities:
        graph = read_city_graph(str(ROOT / "out" / "cities" / f"{city}.gpkg"))
        scored = block_split(graph) == (TEST if args.split == "test" else VAL)
        for setting in args.settings:
            noise, temperature = (float(v) for v in setting.split(":"))
            rows = []
            for seed in range(args.seeds):
                layout = complete_city(graph, bvae, gmae,
                                       GenerationOptions(keep_existing=False, fill_open_space=True,
                                                         prior_fraction=0.0, seed=seed, choice_noise=noise,
                                                         temperature=temperature, tidy=args.tidy,
                                                         codes_from=args.codes_from))
                generated = {int(b): True for b in layout.generated_blocks if scored[b]}
                rows.append(evaluate_layout(graph, list(zip(layout.footprints, layout.block, layout.height)),
                                            generated))
            cts = [r["cts"] for r in rows]
            print(f"| {city} | {noise:g} | {temperature:g} | {np.mean(np.abs(cts)):.3f} | "
                  f"{', '.join(f'{c:.3f}' for c in cts)} | {np.mean([r['wd_5d'] for r in rows]):.4f} | "
                  f"{np.mean([r['wd_co'] for r in rows]):.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
