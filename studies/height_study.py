"""How well missing heights are predicted (docs/heights.md): every building with a tagged height (not
derived from levels), its whole 1 km cell hidden in turn (cross-validation over cells).

Usage: /usr/bin/python3 studies/height_study.py CITY.gpkg [CITY.gpkg ...] [--folds 5] [--resamples 2000]
       [--hide cells|blocks] [--targets tagged|levels] [--base city|nearest] [--json OUT]

The cells (``--hide blocks``: the blocks) are dealt into folds; for each fold the heights and levels of
every building in its cells are hidden and predicted from the rest of the city. ``--targets levels``
scores the buildings whose height comes from levels instead (setting a only: levels x 3 m is their
height), the ordinary buildings of a city whose heights are mapped as storeys. Setting (a): heights and
levels hidden; the regressor
(``engine.generation.heights``) against the city median and the median of the adjacent blocks' known heights (the
city median where they have none). Setting (b): heights hidden, levels kept: the regressor (levels a
feature) against levels x 3 m, on the buildings that have both. With ``--bvae MODEL``, setting (c): a city
where nothing is known (every height and level hidden): the block VAE's reading
(``engine.generation.decoded_heights``) against the flat default, on every building with a tagged height or levels. MAE and median absolute error in metres; the 95 %
interval of the MAE difference against the better baseline from a bootstrap over the cells.

The table it reproduces: docs/heights.md, "How good it is"; docs/heights.md, "A city where nothing is known (setting c)".
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Dict

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine.models.bvae_data import split_cells  # noqa: E402
from engine.graph.graph_file import read_city_graph  # noqa: E402
from engine.generation.heights import (DEFAULT_HEIGHT_M, HeightContext, HeightOptions, fit_predict,
                                       levels_of, nearby_medians)
from engine.reading.osm_tags import STOREY_HEIGHT_M  # noqa: E402

TAGGED = ("height", "building:height")
ADJACENT = "adjacent blocks' median"
#: fewer buildings with a tagged height than this in a city: no row for it
MIN_TARGETS = 20


def bootstrap_interval(errors_a: np.ndarray, errors_b: np.ndarray, cells: np.ndarray, resamples: int,
                       seed: int = 0):
    """95 % interval of mean(errors_a) - mean(errors_b), resampling whole cells."""
    rng = np.random.default_rng(seed)
    unique = np.unique(cells)
    groups = [np.flatnonzero(cells == c) for c in unique]
    differences = []
    for _ in range(resamples):
        chosen = np.concatenate([groups[k] for k in rng.integers(0, len(groups), len(groups))])
        differences.append(errors_a[chosen].mean() - errors_b[chosen].mean())
    return tuple(float(v) for v in np.percentile(differences, [2.5, 97.5]))


def cell(row: Dict) -> str:
    """A table cell: MAE / median absolute error."""
    return f"{row['mae']:.2f} / {row['median_ae']:.2f}"


def fold_of_cells(cells: np.ndarray, folds: int, seed: int = 0) -> np.ndarray:
    """Each building's fold: its 1 km cell's (or its unit's: a block id), the cells dealt at random into
    ``folds`` folds."""
    unique = np.unique(cells)
    order = np.random.default_rng(seed).permutation(len(unique))
    fold_of = np.empty(len(unique), dtype=np.int64)
    fold_of[order] = np.arange(len(unique)) % folds
    return fold_of[np.searchsorted(unique, cells)]


def tagged_buildings(graph, kinds=TAGGED) -> tuple:
    """Each building's 1 km cell (-1: in no block) and whether it has a height of ``kinds`` (height sources)
    and a block."""
    block = graph.building_block
    inside = block >= 0
    cells = np.full(len(graph.buildings), -1)
    cells[inside] = split_cells(graph.centroids)[block[inside]]
    return cells, np.array([s in kinds for s in graph.height_sources]) & np.isfinite(graph.heights) & inside


def study_unknown_city(path: str, bvae, resamples: int) -> Dict:
    """Setting (c): every height and level of the city hidden; the block VAE against the flat default, on
    every building with a real height (tagged, or levels x 3 m: nothing of either is seen)."""
    from engine.generation.decoded_heights import decoded_heights
    graph = read_city_graph(path)
    cells, _ = tagged_buildings(graph)
    targets = np.flatnonzero(np.isfinite(graph.heights) & (graph.building_block >= 0))
    result: Dict = {"city": graph.name, "targets": int(len(targets))}
    if len(targets) < MIN_TARGETS:
        return result
    real = graph.heights[targets]
    errors = {"default": np.abs(DEFAULT_HEIGHT_M - real), "block VAE": np.abs(decoded_heights(graph, bvae, targets) - real)}
    result["c"] = {name: {"mae": float(e.mean()), "median_ae": float(np.median(e))} for name, e in errors.items()}
    low, high = bootstrap_interval(errors["block VAE"], errors["default"], cells[targets], resamples)
    result["c"]["vs_default"] = {"mae_gain_pct": 100 * (1 - errors["block VAE"].mean() / errors["default"].mean()),
                                 "difference_ci95_m": [low, high], "cells": int(len(np.unique(cells[targets])))}
    return result


def study_city(path: str, resamples: int, folds: int, options: HeightOptions, unit: str = "cells",
               kinds=TAGGED) -> Dict:
    """Cross-validation over whole 1 km cells (``unit`` ``cells``) or whole blocks (``blocks``): each fold's
    units hidden in turn, predicted from the rest."""
    graph = read_city_graph(path)
    block = graph.building_block
    inside = block >= 0
    cells, tagged = tagged_buildings(graph, kinds)
    result: Dict = {"city": graph.name, "buildings": len(graph.buildings), "tagged": int(tagged.sum()), "unit": unit,
                    "targets_of": list(kinds)}
    fold = fold_of_cells(cells if unit == "cells" else np.where(inside, block, -1), folds)
    levels = levels_of(graph)
    context = HeightContext.of(graph)
    rows_a = {"city median": [], ADJACENT: [], "regressor": []}
    rows_b = {"levels x 3 m": [], "regressor": []}
    real_a, cells_a, real_b, cells_b = [], [], [], []
    for k in range(folds):
        hidden_here = (fold == k) & inside
        targets = np.flatnonzero(hidden_here & tagged)
        if len(targets) == 0:
            continue
        hidden = graph.heights.copy()
        hidden[hidden_here] = np.nan
        if not np.isfinite(hidden).any():
            continue
        median = float(np.nanmedian(hidden))
        levels_a = levels.copy()
        levels_a[hidden_here] = np.nan
        rows_a["city median"].append(np.full(len(targets), median))
        rows_a[ADJACENT].append(nearby_medians(graph, hidden, targets))   # their blocks hidden whole: the
        #                                   adjacent blocks' median, else the city's
        rows_a["regressor"].append(fit_predict(graph, hidden, levels_a, targets, options, context)[0])
        real_a.append(graph.heights[targets])
        cells_a.append(cells[targets])
        with_levels = targets[np.isfinite(levels[targets])]
        if len(with_levels):
            rows_b["levels x 3 m"].append(levels[with_levels] * STOREY_HEIGHT_M)
            rows_b["regressor"].append(fit_predict(graph, hidden, levels, with_levels, options, context)[0])
            real_b.append(graph.heights[with_levels])
            cells_b.append(cells[with_levels])
    result["targets"] = int(sum(len(r) for r in real_a))
    if result["targets"] < MIN_TARGETS:
        return result
    real, target_cells = np.concatenate(real_a), np.concatenate(cells_a)
    errors = {name: np.abs(np.concatenate(values) - real) for name, values in rows_a.items()}
    result["a"] = {name: {"mae": float(e.mean()), "median_ae": float(np.median(e))} for name, e in errors.items()}
    best = min(("city median", ADJACENT), key=lambda n: errors[n].mean())
    low, high = bootstrap_interval(errors["regressor"], errors[best], target_cells, resamples)
    result["a"]["vs_best_baseline"] = {"baseline": best, "mae_gain_pct": 100 * (1 - errors["regressor"].mean()
                                                                                 / errors[best].mean()),
                                       "difference_ci95_m": [low, high],
                                       "cells": int(len(np.unique(target_cells)))}
    result["b_targets"] = int(sum(len(r) for r in real_b))
    if result["b_targets"] >= MIN_TARGETS:
        real, target_cells = np.concatenate(real_b), np.concatenate(cells_b)
        errors = {name: np.abs(np.concatenate(values) - real) for name, values in rows_b.items()}
        low, high = bootstrap_interval(errors["regressor"], errors["levels x 3 m"], target_cells, resamples)
        result["b"] = {name: {"mae": float(e.mean()), "median_ae": float(np.median(e))} for name, e in errors.items()}
        result["b"]["difference_ci95_m"] = [low, high]
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cities", nargs="+")
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--folds", type=int, default=5, help="folds of whole 1 km cells or blocks (default 5)")
    parser.add_argument("--hide", choices=("cells", "blocks"), default="cells",
                        help="what a fold hides: whole 1 km cells (a district without heights; default) or whole "
                        "blocks (heights missing here and there); the bootstrap resamples cells either way")
    parser.add_argument("--targets", choices=("tagged", "levels"), default="tagged",
                        help="whose heights are hidden and scored: buildings with a tagged height (default), or "
                        "those whose height comes from levels (their levels hidden too in setting a)")
    parser.add_argument("--base", choices=("city", "nearest"), default=HeightOptions.base)
    parser.add_argument("--no-context", action="store_true", help="the regressor without the known heights around")
    parser.add_argument("--bvae", help="setting (c) instead, with this block VAE model file: cities where nothing "
                        "is known (judge it on cities the model was not trained on)")
    parser.add_argument("--json")
    args = parser.parse_args()
    if args.bvae:
        return report_unknown_cities(args)
    options = HeightOptions(base=args.base, context=not args.no_context)
    results = [study_city(c, args.resamples, args.folds, options, args.hide,
                          TAGGED if args.targets == "tagged" else ("levels",)) for c in args.cities]
    print("| city | setting | targets | city median MAE / MdAE | adjacent blocks MAE / MdAE | regressor MAE / MdAE "
          "| gain vs better baseline | 95 % CI of MAE difference (m) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        if "a" not in r:
            print(f"| {r['city']} | a | {r['targets']} | too few tagged heights in the test cells | | | | |")
            continue
        a, v = r["a"], r["a"]["vs_best_baseline"]
        print(f"| {r['city']} | a | {r['targets']} ({v['cells']} cells) | {cell(a['city median'])} | "
              f"{cell(a[ADJACENT])} | {cell(a['regressor'])} | "
              f"{v['mae_gain_pct']:.1f} % | {v['difference_ci95_m'][0]:.2f} to {v['difference_ci95_m'][1]:.2f} |")
        if "b" in r:
            b = r["b"]
            print(f"| {r['city']} | b | {r['b_targets']} | levels x 3 m: {cell(b['levels x 3 m'])} | | "
                  f"{cell(b['regressor'])} | | {b['difference_ci95_m'][0]:.2f} to {b['difference_ci95_m'][1]:.2f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


def report_unknown_cities(args) -> int:
    """Setting (c)'s table (and JSON)."""
    from engine.common.runtime import use_threads
    from engine.models.bvae_model import load_model
    use_threads()
    bvae = load_model(args.bvae)
    results = [study_unknown_city(c, bvae, args.resamples) for c in args.cities]
    print("| city | targets (cells) | default 7 m MAE / MdAE | block VAE MAE / MdAE | gain | 95 % CI of MAE difference (m) |")
    print("|---|---|---|---|---|---|")
    for r in results:
        if "c" not in r:
            print(f"| {r['city']} | {r['targets']} | too few tagged heights | | | |")
            continue
        c, v = r["c"], r["c"]["vs_default"]
        print(f"| {r['city']} | {r['targets']} ({v['cells']}) | {cell(c['default'])} | {cell(c['block VAE'])} | "
              f"{v['mae_gain_pct']:.1f} % | {v['difference_ci95_m'][0]:.2f} to {v['difference_ci95_m'][1]:.2f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
