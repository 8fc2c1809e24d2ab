"""The partial-city benchmark (issue 26): a contiguous part of a city hidden, the rest known, the hidden part
completed with and without adapting the GMAE to the known part, scored against the real buildings.

Usage: /usr/bin/python3 scripts/adapt_bench.py [--cities porto taipei reisterstown sanfrancisco]
       [--shares 0.5 0.25] [--seeds 2] [--resamples 400] [--json out/eval/adapt_bench.json]

For each city (``out/cities/CITY.gpkg``; by default the held-out cities, never trained on) and share, the
1 km split cells holding its occupied well-mapped blocks are ordered west to east and the first ``share``
of them is hidden: their blocks lose their buildings and are no longer known, as in a city mapped only in
part. ``adapt`` (``engine.generation.adapt``, its defaults, the seed) learns from the rest; each row then completes
the city (``generate`` with the kept buildings) and the hidden occupied blocks are scored against the real
buildings: |CTS|, WD-5D, WD-CO, Overlap and Out-Blk (``evaluate_layout``), and the mean generated height
against the real one where the hidden blocks have real heights. Rows: ``adapted`` (the adapted GMAE, the
default code pool), ``shipped`` (the shipped GMAE), ``copy (city)`` (the shape-nearest of the city's own
known blocks), ``copy (bank + city)`` (``copy`` as generate runs it: the shipped bank and the city's
known blocks) and ``independent``. The interval is the 95 % paired bootstrap of the hidden blocks' 1 km
cells (``heldout_eval.bootstrap``) of ``adapted`` minus each other row, seeds pooled.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Dict, List

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

ROWS = ("adapted", "adapted (city pool)", "shipped", "shipped (city pool)", "copy (city)", "copy (bank + city)",
        "independent")


def hidden_part(graph, share: float) -> np.ndarray:
    """(bool per block) the occupied well-mapped blocks of the westmost ``share`` of their 1 km cells."""
    from engine.models.bvae_data import block_split, split_cells
    cells = split_cells(graph.centroids)
    scored = (block_split(graph) >= 0) & (graph.n_buildings_per_block > 0)
    unique = np.unique(cells[scored])
    west = sorted(unique, key=lambda c: (graph.centroids[cells == c, 0].mean(), c))
    chosen = west[:max(1, int(round(share * len(unique))))]
    return scored & np.isin(cells, chosen)


def without_buildings(graph, blocks: np.ndarray):
    """The city graph as a user with ``blocks`` unmapped would have it: their buildings gone, the blocks no
    longer known."""
    from engine.common.polygon_store import PolygonStore
    keep = np.flatnonzero(~np.isin(graph.building_block, np.flatnonzero(blocks)))
    store = PolygonStore()
    for i in keep:
        store.append_from(graph.buildings, int(i))
    pick = lambda values: None if values is None else [values[i] for i in keep]  # noqa: E731
    known_reason = [("" if blocks[b] else r) for b, r in enumerate(graph.known_reason)]
    return dataclasses.replace(
        graph, buildings=store, building_block=graph.building_block[keep], heights=graph.heights[keep],
        height_sources=pick(graph.height_sources), building_source_ids=pick(graph.building_source_ids),
        inside_share=graph.inside_share[keep], known=graph.known & ~blocks, known_reason=known_reason,
        levels=None if graph.levels is None else graph.levels[keep],
        building_attributes=pick(graph.building_attributes))


def with_bank(gmae, bank):
    import copy
    other = copy.copy(gmae)
    other.bank = bank
    return other


def run_rows(graph, partial, hidden, bvae, gmae, seed: int) -> Dict:
    """Every row's layout of ``partial`` scored on the hidden blocks, and the adaptation's record."""
    from engine.generation.adapt import AdaptConfig, adapt_gmae
    from engine.evaluation.evaluate import evaluate_layout
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.models.gmae_model import CodeBank
    from heldout_eval import REAL_HEIGHT_SOURCES, block_terms
    clock = time.monotonic()
    adapted, record = adapt_gmae(partial, bvae, gmae, AdaptConfig(seed=seed))
    record["whole_seconds"] = round(time.monotonic() - clock, 1)
    empty = CodeBank(np.zeros((0, 4), np.float32), np.zeros((0, gmae.bank.q.shape[1]), np.int64))
    specs = {"adapted": (adapted, "gmae"), "adapted (city pool)": (with_bank(adapted, empty), "gmae"),
             "shipped (city pool)": (with_bank(gmae, empty), "gmae"), "shipped": (gmae, "gmae"), "copy (city)": (with_bank(gmae, empty), "copy"),
             "copy (bank + city)": (gmae, "copy"), "independent": (gmae, "independent")}
    out = {"adapt": record}
    real_height = np.isin(np.array(graph.height_sources, dtype=object), REAL_HEIGHT_SOURCES)
    for name, (model, method) in specs.items():
        layout = complete_city(partial, bvae, model, GenerationOptions(keep_existing=True, method=method, seed=seed))
        generated = {int(b): True for b in layout.generated_blocks if hidden[b]}
        blocks = np.array(sorted(generated), dtype=np.int64)
        metrics = evaluate_layout(graph, list(zip(layout.footprints, layout.block, layout.height)), generated)
        terms, made, real = block_terms(graph, layout, blocks)
        inside = np.isin(np.array(layout.block), blocks) & (np.array(layout.origin) < 0)
        out[name] = {"metrics": metrics, "blocks": blocks, "parts": (terms, made, real),
                     "height": float(np.mean(np.array(layout.height)[inside])) if inside.any() else float("nan")}
    members = np.isin(graph.building_block, np.flatnonzero(hidden)) & real_height
    out["real_height"] = float(np.mean(graph.heights[members])) if members.sum() >= 20 else float("nan")
    return out


def main() -> int:
    from engine.models.bvae_data import split_cells
    from engine.graph.graph_file import read_city_graph
    from engine.common.resources import shipped_model
    from engine.common.runtime import use_threads
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    from heldout_eval import COMPARED, bootstrap
    from prepare_cities import HELDOUT_CITIES
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cities", nargs="+", default=list(HELDOUT_CITIES))
    parser.add_argument("--shares", nargs="+", type=float, default=[0.5, 0.25])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--resamples", type=int, default=400)
    parser.add_argument("--json", default=str(ROOT / "out" / "eval" / "adapt_bench.json"))
    args = parser.parse_args()
    use_threads()
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    results: List[Dict] = []
    print("| city | hidden | row | |CTS| | WD-5D | WD-CO | Overlap % | Out-Blk % | height m (real) | "
          "adapted minus row: 95 % intervals of |CTS| / WD-5D / WD-CO |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for city in args.cities:
        graph = read_city_graph(str(ROOT / "out" / "cities" / f"{city}.gpkg"))
        cells = split_cells(graph.centroids)
        for share in args.shares:
            hidden = hidden_part(graph, share)
            partial = without_buildings(graph, hidden)
            runs = [run_rows(graph, partial, hidden, bvae, gmae, seed) for seed in range(args.seeds)]
            summary = {"city": city, "share": share, "hidden_blocks": int(hidden.sum()),
                       "hidden_cells": int(len(np.unique(cells[hidden]))),
                       "adapt": [r["adapt"] for r in runs], "rows": {}}
            for name in ROWS:
                metrics = {k: float(np.mean([abs(r[name]["metrics"][k]) if k == "cts" else r[name]["metrics"][k]
                                             for r in runs]))
                           for k in ("cts", "wd_5d", "wd_co", "overlap_pct", "out_block_pct")}
                height = float(np.nanmean([r[name]["height"] for r in runs]))
                row = {**metrics, "height": height}
                if name != "adapted":
                    draws = np.concatenate([bootstrap([{m: (cells[r[m]["blocks"]], r[m]["parts"])
                                                        for m in ("adapted", name)}], "adapted", name,
                                                      args.resamples, seed) for seed, r in enumerate(runs)])
                    row["ci95"] = [[float(v) for v in np.percentile(draws[:, k], [2.5, 97.5])]
                                   for k in range(len(COMPARED))]
                summary["rows"][name] = row
                real = np.nanmean([r["real_height"] for r in runs]) if runs else float("nan")
                intervals = " / ".join(f"{lo:+.3f} to {hi:+.3f}" for lo, hi in row.get("ci95", [])) or "-"
                print(f"| {city} | {share:g} ({summary['hidden_blocks']} blocks, {summary['hidden_cells']} cells) | "
                      f"{name} | {row['cts']:.3f} | {row['wd_5d']:.4f} | {row['wd_co']:.2f} | "
                      f"{row['overlap_pct']:.2f} | {row['out_block_pct']:.2f} | "
                      f"{height:.1f} ({real:.1f}) | {intervals} |", flush=True)
            results.append(summary)
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
