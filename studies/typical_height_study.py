"""Generated heights from roads with a typical height given: the block VAE's as decoded against those set
around the given level (``height_calibration.leveled_heights``), docs/heights.md.

Usage: /usr/bin/python3 studies/typical_height_study.py CITY.gpkg [CITY.gpkg ...] [--seeds 1 2]
       [--strengths 0 0.25 0.5 1] [--resamples 2000] [--json OUT]

Each city is generated from its roads alone (the default method and models, as ``generate --prior-fraction
0`` does). The typical height given is the median of the city's real heights (tagged or from levels): what
a user who knows the city would type. Every generated block whose real buildings have real heights is
scored: the mean height of its generated buildings against the mean of its real ones (block MAE, m), and,
over all scored blocks, the generated buildings' mean, p5-p95 spread and 1-D Wasserstein distance (m) to
the real ones' heights. Rows: the block VAE's
heights, and the heights around the given level for each strength (the share of the model's log-height
variation kept; ``level_layout_heights``, as ``generate --typical-height`` runs it). With one strength, the 95 % interval of its block MAE minus the block VAE's, from a paired
bootstrap over 1 km cells (seeds pooled). Choose the strength on training cities; report on held-out ones.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Dict, List

import numpy as np
from scipy.stats import wasserstein_distance

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from engine.common.resources import shipped_model  # noqa: E402
from engine.common.runtime import use_threads  # noqa: E402
from engine.generation.height_calibration import REAL_SOURCES, level_layout_heights  # noqa: E402
from engine.generation.layout import complete_city  # noqa: E402
from engine.generation.options import GenerationOptions  # noqa: E402
from engine.generation.schema import HEIGHT_SOURCES  # noqa: E402
from engine.graph.graph_file import read_city_graph  # noqa: E402
from engine.models.bvae_data import split_cells  # noqa: E402
from height_calibration_study import MODEL, block_means, gain_columns, gain_on_model  # noqa: E402


def spread(values: np.ndarray) -> float:
    """p95 - p5."""
    return float(np.percentile(values, 95) - np.percentile(values, 5))


def distance(generated: np.ndarray, real: np.ndarray) -> float:
    """The 1-D Wasserstein distance (m) between generated and real heights."""
    return float(wasserstein_distance(generated, real))


def study_city(path: str, bvae, gmae, seeds, strengths) -> Dict:
    """Per scored block (all seeds): its cell, real mean, each row's generated mean; and every scored
    building's real and generated heights."""
    graph = read_city_graph(path)
    real_source = np.array([HEIGHT_SOURCES.get(s, "") in REAL_SOURCES for s in graph.height_sources])
    real_source &= np.isfinite(graph.heights) & (graph.heights > 0)
    typical = float(np.median(graph.heights[real_source])) if real_source.any() else float("nan")
    cells = split_cells(graph.centroids)
    names = [MODEL] + [f"level, strength {s:g}" for s in strengths]
    rows: Dict[str, list] = {"cell": [], "real": [], **{n: [] for n in names}}
    buildings: Dict[str, list] = {"real": [], **{n: [] for n in names}}
    for seed in seeds:
        layout = complete_city(graph, bvae, gmae, GenerationOptions(keep_existing=False, prior_fraction=0.0,
                                                                    seed=seed, calibrate_heights=False))
        model = np.asarray(layout.height, dtype=float)
        generated = np.asarray(layout.origin) < 0
        heights = {MODEL: model}
        for s in strengths:                  # as generate --typical-height does, at each strength
            leveled, sources = list(layout.height), list(layout.height_source)
            level_layout_heights(leveled, sources, layout.origin, typical, s)
            heights[f"level, strength {s:g}"] = np.asarray(leveled, dtype=float)
        means = {n: block_means(graph, layout, list(h)) for n, h in heights.items()}
        block_of = np.asarray(layout.block)
        for b in means[MODEL]:
            members = graph.buildings_of(b)
            members = members[real_source[members]]
            if len(members) == 0:
                continue
            rows["cell"].append(int(cells[b]))
            rows["real"].append(float(np.mean(graph.heights[members])))
            buildings["real"].extend(graph.heights[members].tolist())
            mine = generated & (block_of == b)
            for n in names:
                rows[n].append(means[n][b])
                buildings[n].extend(heights[n][mine].tolist())
    return {"city": graph.name, "typical": typical, **{k: np.array(v) for k, v in rows.items()},
            "buildings": {k: np.array(v) for k, v in buildings.items()}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cities", nargs="+")
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--strengths", nargs="+", type=float, default=[0.0, 0.25, 0.5, 1.0])
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--json")
    args = parser.parse_args()
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    use_threads()
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    names = [MODEL] + [f"level, strength {s:g}" for s in args.strengths]
    one = len(args.strengths) == 1
    print("| city | blocks (cells) | typical given | real mean / spread | "
          + " | ".join(f"{n}: block MAE / mean / spread / WD" for n in names)
          + (" | gain | 95 % CI of the MAE difference (m) |" if one else " |"))
    print("|---" * (4 + len(names) + (2 if one else 0)) + "|")
    results: List[Dict] = []
    for path in args.cities:
        r = study_city(path, bvae, gmae, args.seeds, args.strengths)
        if len(r["real"]) == 0:
            print(f"| {r['city']} | 0 | no real heights in its generated blocks |" + " |" * (len(names) + 1))
            continue
        real_b = r["buildings"]["real"]
        errors = {n: np.abs(r[n] - r["real"]) for n in names}
        line = (f"| {r['city']} | {len(r['real'])} ({len(np.unique(r['cell']))}) | {r['typical']:.1f} | "
                f"{real_b.mean():.1f} / {spread(real_b):.1f} | "
                + " | ".join(f"{errors[n].mean():.2f} / {r['buildings'][n].mean():.1f} / "
                             f"{spread(r['buildings'][n]):.1f} / {distance(r['buildings'][n], real_b):.2f}"
                             for n in names))
        summary = {"city": r["city"], "blocks": int(len(r["real"])), "cells": int(len(np.unique(r["cell"]))),
                   "typical": r["typical"], "real_mean": float(real_b.mean()), "real_spread": spread(real_b),
                   "rows": {n: {"block_mae": float(errors[n].mean()), "mean": float(r["buildings"][n].mean()),
                                "spread": spread(r["buildings"][n]),
                                "wasserstein_m": distance(r["buildings"][n], real_b)} for n in names}}
        if one:
            summary.update(gain_on_model(errors, names[1], r["cell"], args.resamples))
            line += gain_columns(summary)
        print(line + " |", flush=True)
        results.append(summary)
    if args.json:
        Path(args.json).write_text(json.dumps({"seeds": args.seeds, "strengths": args.strengths,
                                               "resamples": args.resamples, "cities": results}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
