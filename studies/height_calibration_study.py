"""Generated heights in completion: the block VAE's as decoded against those calibrated to the city's known
heights (``engine.generation.height_calibration``), docs/heights.md.

Usage: /usr/bin/python3 studies/height_calibration_study.py CITY.gpkg [CITY.gpkg ...] [--fraction 0.5]
       [--seeds 1 2 3 4] [--strengths 0.25] [--resamples 2000] [--json OUT]

Each city is generated with a share ``--fraction`` of its occupied blocks kept (the default method and
models, as ``generate --prior-fraction`` does); the other blocks are generated, and each generated block
whose real buildings have real heights (tagged or levels) is scored: the mean height of its generated
buildings against the mean real height of its real ones (block MAE, m). Rows: the block VAE's heights
(``--model-heights``), the calibrated ones for each strength, and the known heights' median for every
generated building. With one strength, the 95 % interval of the calibrated MAE minus the block VAE's,
from a paired bootstrap over 1 km cells (seeds pooled). Choose strengths on training cities; report on
held-out ones.

The table it reproduces: docs/heights.md, "Generated buildings in completion: calibrated to the city's known heights".
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Dict, List

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from engine.models.bvae_data import split_cells  # noqa: E402
from engine.graph.graph_file import read_city_graph  # noqa: E402
from engine.generation.height_calibration import REAL_SOURCES, STRENGTH, calibrate_layout_heights  # noqa: E402
from engine.generation.layout import complete_city  # noqa: E402
from engine.generation.options import GenerationOptions
from engine.common.resources import shipped_model  # noqa: E402
from engine.common.runtime import use_threads  # noqa: E402
from engine.generation.schema import HEIGHT_SOURCES  # noqa: E402
from height_study import bootstrap_interval  # noqa: E402

MODEL, MEDIAN = "block VAE", "known median"


def block_means(graph, layout, heights: List[float]) -> Dict[int, float]:
    """{generated block: mean of its generated buildings' ``heights``}."""
    sums: Dict[int, List[float]] = {}
    for h, b, o in zip(heights, layout.block, layout.origin):
        if o < 0:
            sums.setdefault(int(b), []).append(h)
    return {b: float(np.mean(v)) for b, v in sums.items()}


def gain_on_model(errors: Dict[str, np.ndarray], row: str, cells: np.ndarray, resamples: int) -> Dict:
    """``row``'s block MAE gain (%) on the block VAE's, and the 95 % cell-bootstrap interval (m) of the
    difference (``height_study.bootstrap_interval``)."""
    low, high = bootstrap_interval(errors[row], errors[MODEL], cells, resamples)
    return {"gain_pct": 100 * (1 - errors[row].mean() / errors[MODEL].mean()), "difference_ci95_m": [low, high]}


def gain_columns(gain: Dict) -> str:
    """The table's gain and interval columns of ``gain_on_model``'s result."""
    low, high = gain["difference_ci95_m"]
    return f" | {gain['gain_pct']:.1f} % | {low:.2f} to {high:.2f}"


def study_city(path: str, bvae, gmae, fraction: float, seeds, strengths) -> Dict:
    """Per scored block (all seeds): its cell, real mean, and each row's generated mean."""
    graph = read_city_graph(path)
    real_source = np.array([HEIGHT_SOURCES.get(s, "") in REAL_SOURCES for s in graph.height_sources])
    cells = split_cells(graph.centroids)
    rows: Dict[str, list] = {"cell": [], "real": [], MODEL: [], MEDIAN: [], **{f"calibrated {s:g}": [] for s in strengths}}
    for seed in seeds:
        layout = complete_city(graph, bvae, gmae,
                               GenerationOptions(keep_existing=False, prior_fraction=fraction, seed=seed,
                                                 calibrate_heights=False))
        kept_real = [h for h, o in zip(layout.height, layout.origin) if o >= 0 and real_source[o] and np.isfinite(h)]
        if not kept_real:
            continue
        means = {MODEL: block_means(graph, layout, layout.height),
                 MEDIAN: block_means(graph, layout, [float(np.median(kept_real))] * len(layout.height))}
        for s in strengths:
            heights, sources = list(layout.height), list(layout.height_source)
            if not calibrate_layout_heights(layout.footprints, heights, sources, layout.origin, strength=s):
                break
            means[f"calibrated {s:g}"] = block_means(graph, layout, heights)
        else:
            for b, value in means[MODEL].items():
                members = graph.buildings_of(b)
                members = members[real_source[members]]
                if len(members) == 0:
                    continue
                rows["cell"].append(int(cells[b]))
                rows["real"].append(float(np.mean(graph.heights[members])))
                for name in means:
                    rows[name].append(means[name][b])
    return {"city": graph.name, **{k: np.array(v) for k, v in rows.items()}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cities", nargs="+")
    parser.add_argument("--fraction", type=float, default=0.5)
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3, 4])
    parser.add_argument("--strengths", nargs="+", type=float, default=[STRENGTH])
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--json")
    args = parser.parse_args()
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    use_threads()
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    names = [MODEL] + [f"calibrated {s:g}" for s in args.strengths] + [MEDIAN]
    one = len(args.strengths) == 1
    print("| city | blocks (cells) | real mean | " + " | ".join(f"{n}: MAE / mean" for n in names)
          + (" | gain | 95 % CI of the MAE difference (m) |" if one else " |"))
    print("|---" * (3 + len(names) + (2 if one else 0)) + "|")
    results = []
    for path in args.cities:
        r = study_city(path, bvae, gmae, args.fraction, args.seeds, args.strengths)
        if len(r["real"]) == 0:
            print(f"| {r['city']} | 0 | too few real heights among the kept buildings |" + " |" * (len(names) + 1))
            continue
        errors = {n: np.abs(r[n] - r["real"]) for n in names}
        line = (f"| {r['city']} | {len(r['real'])} ({len(np.unique(r['cell']))}) | {r['real'].mean():.1f} | "
                + " | ".join(f"{errors[n].mean():.2f} / {r[n].mean():.1f}" for n in names))
        summary = {"city": r["city"], "blocks": int(len(r["real"])), "cells": int(len(np.unique(r["cell"]))),
                   "real_mean": float(r["real"].mean()),
                   "rows": {n: {"block_mae": float(errors[n].mean()), "mean": float(r[n].mean())} for n in names}}
        if one:
            summary.update(gain_on_model(errors, names[1], r["cell"], args.resamples))
            line += gain_columns(summary)
        print(line + " |", flush=True)
        results.append(summary)
    if args.json:
        Path(args.json).write_text(json.dumps({"fraction": args.fraction, "seeds": args.seeds,
                                               "resamples": args.resamples, "cities": results}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
