"""Which generation settings fit a redesigned area to its surroundings: the code pool with more or less
ranking noise, and COHO's drawn bins, against ``independent``, on areas of the validation cells of training
cities (cells the models never trained on as targets; the held-out cities stay for make regen-bench).

Usage: /usr/bin/python3 studies/regen_settings.py [--cities queens florence astana vancouver]
       [--areas 8] [--settings pool:3 pool:10 pool:30 bins:3]

For each setting (``CODES:CHOICE_NOISE``) and ``independent``: the signed and absolute pooled CTS of the
regenerated blocks, the mean |CTS| of an area, WD-5D and WD-CO (``heldout_eval.compared_metrics``), over every
city's areas (seed 0).

The table it reproduces: docs/redesign.md, "Tried and not kept".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))


def main() -> int:
    from engine.models.bvae_data import VAL
    from engine.models.bvae_model import load_model
    from engine.graph.graph_file import read_city_graph
    from engine.models.gmae_model import load_gmae
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.common.resources import shipped_model
    from engine.common.runtime import use_threads
    from heldout_eval import compared_metrics
    from regen_bench import draw_areas, scored
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cities", nargs="+", default=["queens", "florence", "astana", "vancouver"])
    parser.add_argument("--areas", type=int, default=8)
    parser.add_argument("--settings", nargs="+", default=["pool:3", "pool:10", "pool:30", "bins:3"])
    args = parser.parse_args()
    use_threads()
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    rows = {name: [] for name in args.settings + ["independent"]}
    for city in args.cities:
        graph = read_city_graph(str(ROOT / "out" / "cities" / f"{city}.gpkg"))
        for blocks, _ in draw_areas(graph, args.areas, np.random.default_rng(0), split_wanted=VAL):
            area = np.zeros(graph.n_blocks, dtype=bool)
            area[blocks] = True
            for name in rows:
                if name == "independent":
                    options = GenerationOptions(method="independent")
                else:
                    codes, noise = name.split(":")
                    options = GenerationOptions(codes_from=codes, choice_noise=float(noise))
                rows[name].append(scored(graph, complete_city(graph, bvae, gmae, options, regenerate=area), blocks))
        print(f"{city}: {len(rows['independent'])} areas so far", file=sys.stderr, flush=True)
    print("| setting | areas (blocks) | CTS, signed | \\|CTS\\| | \\|CTS\\| per area | WD-5D | WD-CO |")
    print("|---|---|---|---|---|---|---|")
    for name, scores in rows.items():
        terms = np.concatenate([s["parts"][0] for s in scores])
        made = [m for s in scores for m in s["parts"][1]]
        real = [r for s in scores for r in s["parts"][2]]
        cts, wd5, wdco = compared_metrics(terms, made, real)
        per_area = np.mean([abs(s["metrics"]["cts"]) for s in scores])
        print(f"| {name} | {len(scores)} ({len(terms)}) | {np.nanmean(terms):+.3f} | {cts:.3f} | {per_area:.3f} | "
              f"{wd5:.4f} | {wdco:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
