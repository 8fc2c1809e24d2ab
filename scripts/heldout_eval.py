"""The generation benchmark of the paper's Tab. 1 on held-out real data, as markdown tables and JSON.

Usage: /usr/bin/python3 scripts/heldout_eval.py [--cities queens liechtenstein] [--fractions 0 0.1 0.5]
       [--seeds 5] [--methods gmae gmae_pool gmae_T1 gmae_pool_T1 copy copy_K4 independent random]
       [--json out/eval/heldout.json]
       [--bvae MODEL] [--model MODEL] [--split test|val] [--candidates K]

For every city, prior fraction F, seed and method the whole city is generated (a random share F of its
occupied blocks kept as priors, every other block generated) and only the generated blocks of the city's
held-out test cells (the spatial split that both models were trained without) are scored with
``evaluate_layout``. ``gmae_T1`` is the GMAE with one step (``gmae_pool_T1`` the same with codes from the pool), ``gmae_raw`` the GMAE without tidying (the
decoder's footprints as they are; every other row is tidied), ``gmae_pool`` the GMAE whose accepted blocks
take the most likely real code of the known blocks most similar in shape (``generate --codes-from pool``),
``copy_K4`` one of the same four candidates at random (``generate --method copy --candidates 4``: the pool
without the GMAE's choice). The table gives the mean over seeds and, for |CTS|, the standard deviation.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("cts", "ct_real", "ct_gen", "wd_5d", "wd_co", "overlap_pct", "out_block_pct", "n_blocks_scored")
METHODS = {"gmae": ("gmae", 12, "cosine"), "gmae_T1": ("gmae", 1, "cosine"), "gmae_T20": ("gmae", 20, "cosine"),
           "gmae_linear": ("gmae", 12, "linear"), "gmae_log": ("gmae", 12, "log"), "gmae_raw": ("gmae", 12, "cosine"),
           "copy": ("copy", 1, "cosine"), "independent": ("independent", 1, "cosine"),
           "random": ("random", 1, "cosine"), "gmae_pool": ("gmae", 12, "cosine"),
           "gmae_pool_T1": ("gmae", 1, "cosine"), "copy_K4": ("copy", 1, "cosine")}
#: candidates of the methods that do not take the default: copy_K4 draws one of the pool's 4 candidates at
#: random (the pool without the GMAE's choice)
METHOD_CANDIDATES = {"copy_K4": 4}
POOL = ("gmae_pool", "gmae_pool_T1")  # each accepted block takes the most likely code of its pool (generate --codes-from pool)
RAW = ("gmae_raw",)   # the decoder's footprints untidied (overlaps and buildings outside their block kept)


def city_cells(city: str, split: str):
    """The city graph ``out/cities/CITY.gpkg`` and its held-out cells (bool per block): ``split`` test or val."""
    from engine.bvae_data import TEST, VAL, block_split
    from engine.citygraph import read_city_graph
    graph = read_city_graph(str(ROOT / "out" / "cities" / f"{city}.gpkg"))
    return graph, block_split(graph) == (TEST if split == "test" else VAL)


def print_header(columns) -> None:
    """A markdown table's first two lines."""
    print("| " + " | ".join(columns) + " |")
    print("|---" * len(columns) + "|")


def with_neighbours(graph, blocks: np.ndarray) -> np.ndarray:
    """``blocks`` (bool per block) and their graph neighbours: the blocks to decode for scoring ``blocks``
    (CT reads the neighbours' layouts too)."""
    around = blocks.copy()
    for i, j in graph.edges:
        around[i] |= blocks[j]
        around[j] |= blocks[i]
    return around


def score_heldout(graph, bvae, gmae, fraction: float, seed: int, method: str, test: np.ndarray,
                  steps: int = 0, schedule: str = "", candidates: int = 0) -> dict:
    """Generate ``graph`` and score its generated blocks inside ``test`` (bool per block); ``steps``,
    ``schedule`` and (gmae_pool) ``candidates``, where given, replace the defaults."""
    from engine.evaluate import evaluate_layout
    from engine.layout import complete_city
    kind, method_steps, method_schedule = METHODS[method]
    steps, schedule = steps or method_steps, schedule or method_schedule
    layout = complete_city(graph, bvae, gmae, keep_existing=False, prior_fraction=fraction, steps=steps,
                           schedule=schedule, method=kind, seed=seed, decode=with_neighbours(graph, test),
                           tidy=method not in RAW,
                           codes_from="pool" if method in POOL else "bins",
                           candidates=candidates if candidates and method in POOL else METHOD_CANDIDATES.get(method))
    generated = {int(b): True for b in layout.generated_blocks if test[b]}
    return evaluate_layout(graph, list(zip(layout.footprints, layout.block, layout.height)), generated)


def summarise(rows: list) -> dict:
    out = {k: float(np.mean([r[k] for r in rows])) for k in KEYS}
    out["abs_cts"] = float(np.mean([abs(r["cts"]) for r in rows]))
    out["abs_cts_std"] = float(np.std([abs(r["cts"]) for r in rows]))
    return out


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.resources import shipped_model
    from engine.train_bvae import load_model
    from engine.train_gmae import load_gmae
    from engine.runtime import use_threads
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cities", nargs="+", default=["queens", "liechtenstein"])
    parser.add_argument("--fractions", nargs="+", type=float, default=[0.0, 0.1, 0.5])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--methods", nargs="+",
                        default=["gmae", "gmae_pool", "gmae_T1", "gmae_pool_T1", "gmae_raw", "copy", "copy_K4",
                                 "independent", "random"],
                        choices=sorted(METHODS))
    parser.add_argument("--bvae", default=shipped_model("bvae.pt"))
    parser.add_argument("--model", default=shipped_model("gmae.pt"))
    parser.add_argument("--json", default=str(ROOT / "out" / "eval" / "heldout.json"))
    parser.add_argument("--split", choices=("test", "val"), default="test",
                        help="score the test cells (the acceptance set) or the validation cells (for choosing "
                             "settings); default %(default)s")
    parser.add_argument("--candidates", type=int, default=0, help="gmae_pool: candidates per block "
                                                                   "(default: the shipped setting)")
    args = parser.parse_args()
    use_threads()
    bvae, gmae = load_model(args.bvae), load_gmae(args.model)
    results = {}
    started = time.monotonic()
    for city in args.cities:
        graph, test = city_cells(city, args.split)
        for fraction in args.fractions:
            print(f"\n### {city}, held-out {args.split} cells, prior fraction {fraction:g}, {args.seeds} seeds\n")
            print_header(["method", "|cts| (sd)", *KEYS])
            for method in args.methods:
                rows = [score_heldout(graph, bvae, gmae, fraction, seed, method, test, candidates=args.candidates)
                        for seed in range(args.seeds)]
                summary = summarise(rows)
                results[f"{city}/{fraction:g}/{method}"] = {"summary": summary, "runs": rows}
                print(f"| {method} | {summary['abs_cts']:.3f} ({summary['abs_cts_std']:.3f}) | " + " | ".join(
                    f"{summary[k]:.3f}" if k != "n_blocks_scored" else f"{summary[k]:.0f}" for k in KEYS) + " |",
                      flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    with open(args.json, "w", encoding="utf-8") as handle:
        json.dump({"seconds": round(time.monotonic() - started, 1), "bvae": args.bvae, "model": args.model,
                   "results": results}, handle, indent=1)
    print(f"\n{len(results)} settings in {time.monotonic() - started:.0f} s; {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
