"""The generation benchmark of the paper's Tab. 1 on data the models never trained on, with paired bootstraps.

Usage: /usr/bin/python3 scripts/heldout_eval.py [--cities porto ... queens:test ...] [--fractions 0 0.1 0.5]
       [--seeds 3] [--methods gmae_pool gmae_pool_T1 copy independent random] [--resamples 400] [--jobs 2]
       [--json out/eval/heldout.json] [--bvae MODEL] [--model MODEL] [--split test|val]

Two kinds of scored blocks, reported apart: every well-mapped block of a **held-out city** (``prepare_cities.
HELDOUT_CITIES``, never trained on by either model), and the **test cells** of the training cities (the
spatial split both models were trained without; the cities with at least ``MIN_TEST_BLOCKS`` occupied test
blocks, pooled into one group). For every city, prior fraction F, seed and method the whole city is generated
(a random share F of its occupied blocks kept as priors, every other block generated) and its generated
blocks among the scored ones are scored with ``evaluate_layout``. ``gmae_pool`` is what ``generate`` does by
default; ``gmae_pool_T1`` the same in one step; ``gmae`` draws every code dimension's bin (COHO); ``gmae_raw``
is ``gmae`` untidied; ``copy_K4`` one of the pool's 4 candidates at random.

**Paired bootstrap**: for each group, F and seed, the scored blocks' 1 km split cells are drawn with
replacement (the same cells for every method and the real city), ``--resamples`` times; |CTS|, WD-5D and
WD-CO of the first method minus each other method over all seeds' resamples give a 95 % interval. The
heights table compares the first method's generated heights from roads (F = 0) with the real ones where
the city has real heights (tagged or from levels).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Dict, List, Tuple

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
#: (name, digits) of the metrics the bootstrap compares
COMPARED = (("cts", 3), ("wd_5d", 4), ("wd_co", 2))
#: a training city's test cells join the benchmark when they hold at least this many occupied blocks
MIN_TEST_BLOCKS = 20
TEST_GROUP = "test cells"


def city_cells(city: str, split: str):
    """The city graph ``out/cities/CITY.gpkg`` and its scored blocks (bool per block): ``split`` test or val
    cells, or ``all`` (every well-mapped block: a held-out city)."""
    from engine.models.bvae_data import TEST, VAL, block_split
    from engine.graph.graph_file import read_city_graph
    graph = read_city_graph(str(ROOT / "out" / "cities" / f"{city}.gpkg"))
    split_of = block_split(graph)
    return graph, split_of >= 0 if split == "all" else split_of == (TEST if split == "test" else VAL)


def default_cities(split: str) -> List[str]:
    """The held-out cities, then ``CITY:split`` for every training city with enough occupied test blocks."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from prepare_cities import HELDOUT_CITIES, TRAINING_CITIES
    from engine.graph.graph_file import read_city_graph
    from engine.models.bvae_data import TEST, VAL, block_split
    wanted = TEST if split == "test" else VAL
    chosen = []
    for city in TRAINING_CITIES:
        path = ROOT / "out" / "cities" / f"{city}.gpkg"
        if path.exists():
            graph = read_city_graph(str(path))
            if ((block_split(graph) == wanted) & (graph.n_buildings_per_block > 0)).sum() >= MIN_TEST_BLOCKS:
                chosen.append(f"{city}:{split}")
    return list(HELDOUT_CITIES) + chosen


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


def heldout_layout(graph, bvae, gmae, fraction: float, seed: int, method: str, test: np.ndarray,
                   steps: int = 0, schedule: str = "", candidates: int = 0):
    """``graph`` generated by ``method`` with a random share ``fraction`` of its occupied blocks kept, decoded
    where ``test`` (bool per block) and its neighbours need it; ``steps``, ``schedule`` and (gmae_pool)
    ``candidates``, where given, replace the defaults."""
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    kind, method_steps, method_schedule = METHODS[method]
    steps, schedule = steps or method_steps, schedule or method_schedule
    candidates = candidates if candidates and method in POOL else METHOD_CANDIDATES.get(method)
    return complete_city(graph, bvae, gmae,
                         GenerationOptions(keep_existing=False, fill_open_space=True, prior_fraction=fraction,
                                           steps=steps, schedule=schedule, method=kind, seed=seed,
                                           tidy=method not in RAW, codes_from="pool" if method in POOL else "bins",
                                           candidates=candidates),
                         decode=with_neighbours(graph, test))


def score_heldout(graph, bvae, gmae, fraction: float, seed: int, method: str, test: np.ndarray,
                  steps: int = 0, schedule: str = "", candidates: int = 0) -> dict:
    """``heldout_layout`` scored on its generated blocks inside ``test``."""
    from engine.evaluation.evaluate import evaluate_layout
    layout = heldout_layout(graph, bvae, gmae, fraction, seed, method, test, steps, schedule, candidates)
    generated = {int(b): True for b in layout.generated_blocks if test[b]}
    return evaluate_layout(graph, list(zip(layout.footprints, layout.block, layout.height)), generated)


def block_terms(graph, layout, blocks: np.ndarray):
    """What each scored block adds to the metrics: its CT_gen - CT_real term (NaN without a known
    neighbour), its generated and real layouts."""
    from engine.evaluation.evaluate import block_contexts, buildings_by_block, known_layouts
    real, made = known_layouts(graph, buildings_by_block(zip(layout.footprints, layout.block, layout.height)))
    terms = block_contexts(made, blocks, graph.edges) - block_contexts(real, blocks, graph.edges)
    return terms, [made[b] for b in blocks], [real[b] for b in blocks]


def compared_metrics(terms: np.ndarray, made: List, real: List) -> np.ndarray:
    """(|CTS|, WD-5D, WD-CO) of the blocks given (``COMPARED``'s order)."""
    from scipy.stats import wasserstein_distance
    from engine.evaluation.evaluate import wd_5d
    cts = abs(float(np.nanmean(terms))) if np.isfinite(terms).any() else 0.0
    return np.array([cts, wd_5d(real, made),
                     wasserstein_distance([len(r.values) for r in real], [len(g.values) for g in made])])


def summarise(rows: list) -> dict:
    out = {k: float(np.mean([r[k] for r in rows])) for k in KEYS}
    out["abs_cts"] = float(np.mean([abs(r["cts"]) for r in rows]))
    out["abs_cts_std"] = float(np.std([abs(r["cts"]) for r in rows]))
    return out


#: the height sources that are real measurements (tagged heights, or levels times the storey height)
REAL_HEIGHT_SOURCES = ("height", "building:height", "levels")


def run_city(spec: str, bvae, gmae, options: dict) -> Dict[str, np.ndarray]:
    """Every F, seed and method on one ``CITY[:split]``, as arrays named ``CITY/...``: ``run/F/method`` the
    ``KEYS`` of each seed; per ``F/seed/method`` the scored blocks' split cells, CT terms and generated and
    real layouts (``made``, ``real``: their (x, y, l, w, height) rows, ``*_n`` the rows per block) for the
    bootstrap; ``heights_generated`` (F = 0, the first method) and ``heights_real`` of the scored blocks."""
    from engine.models.bvae_data import split_cells
    from engine.evaluation.evaluate import evaluate_layout
    city, _, split = spec.partition(":")
    graph, scored = city_cells(city, split or "all")
    cells = split_cells(graph.centroids)
    out: Dict[str, np.ndarray] = {}
    made_heights: List[float] = []
    for fraction in options["fractions"]:
        for method in options["methods"]:
            rows = []
            for seed in range(options["seeds"]):
                layout = heldout_layout(graph, bvae, gmae, fraction, seed, method, scored)
                generated = {int(b): True for b in layout.generated_blocks if scored[b]}
                blocks = np.array(sorted(b for b in generated if graph.known[b]), dtype=np.int64)
                if len(blocks) == 0:
                    raise SystemExit(f"error: {spec}: no generated block at F = {fraction:g} is known in the real "
                                     "city; nothing to score")
                rows.append([evaluate_layout(graph, list(zip(layout.footprints, layout.block, layout.height)),
                                             generated)[k] for k in KEYS])
                terms, made, real = block_terms(graph, layout, blocks)
                key = f"{city}/{fraction:g}/{seed}/{method}"
                out[key + "/cells"], out[key + "/terms"] = cells[blocks], terms
                for name, layouts in (("made", made), ("real", real)):
                    out[f"{key}/{name}"] = np.concatenate([m.values for m in layouts] + [np.zeros((0, 5))])
                    out[f"{key}/{name}_n"] = np.array([len(m.values) for m in layouts], dtype=np.int64)
                if fraction == 0 and method == options["methods"][0]:
                    inside = np.array([int(b) in generated for b in layout.block], dtype=bool)
                    made_heights.extend(np.asarray(layout.height, float)[inside].tolist())
            out[f"{city}/run/{fraction:g}/{method}"] = np.array(rows, dtype=float)
    real_scored = np.isin(graph.building_block, np.flatnonzero(scored))
    sources = np.isin(np.array(graph.height_sources, dtype=object), REAL_HEIGHT_SOURCES)
    out[f"{city}/heights_real"] = np.asarray(graph.heights, float)[real_scored & sources]
    heights = np.array(made_heights, dtype=float)
    out[f"{city}/heights_generated"] = heights[np.isfinite(heights)]
    return out


def run_cities(specs: List[str], options: dict) -> Dict[str, np.ndarray]:
    """``run_city`` of each city in turn (one worker of ``forked_map``; one torch thread)."""
    from engine.common.runtime import use_threads
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    use_threads(1)
    bvae, gmae = load_model(options["bvae"]), load_gmae(options["model"])
    out: Dict[str, np.ndarray] = {}
    for spec in specs:
        out.update(run_city(spec, bvae, gmae, options))
    return out


def layouts_of(arrays: Dict[str, np.ndarray], key: str, name: str) -> list:
    """The per-block layouts ``key/name`` as ``BlockLayout`` (from their rows and row counts)."""
    from engine.evaluation.evaluate import BlockLayout
    ends = np.cumsum(arrays[f"{key}/{name}_n"])
    return [BlockLayout(v) for v in np.split(arrays[f"{key}/{name}"], ends[:-1])] if len(ends) else []


def bootstrap(parts: List[Tuple[np.ndarray, tuple]], first: str, other: str, resamples: int, seed: int
              ) -> np.ndarray:
    """(resamples, 3) differences first - other of the ``COMPARED`` metrics, cells drawn with replacement.

    ``parts``: per city of the group, {method: (cell per block, (terms, made, real))} of one F and seed; a
    cell is (city, split cell), the same draw for both methods."""
    units = []                                   # (part, blocks of one cell)
    for p, part in enumerate(parts):
        cells = part[first][0]
        units.extend((p, np.flatnonzero(cells == c)) for c in np.unique(cells))
    rng = np.random.default_rng(seed)
    out = np.zeros((resamples, len(COMPARED)))
    for r in range(resamples):
        drawn = [units[k] for k in rng.integers(0, len(units), len(units))]
        values = []
        for method in (first, other):
            terms, made, real = [], [], []
            for p, blocks in drawn:
                t, m, rl = parts[p][method][1]
                terms.append(t[blocks])
                made.extend(m[k] for k in blocks)
                real.extend(rl[k] for k in blocks)
            values.append(compared_metrics(np.concatenate(terms), made, real))
        out[r] = values[0] - values[1]
    return out


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.common.forked import forked_map
    from engine.common.resources import shipped_model
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cities", nargs="+", help="CITY (every well-mapped block: a held-out city) or CITY:test / "
                                                    "CITY:val (its test or validation cells); default: the "
                                                    "held-out cities and every training city's test cells")
    parser.add_argument("--fractions", nargs="+", type=float, default=[0.0, 0.1, 0.5])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--methods", nargs="+", default=["gmae_pool", "gmae_pool_T1", "copy", "independent", "random"],
                        choices=sorted(METHODS), help="the first is compared with each other one")
    parser.add_argument("--resamples", type=int, default=400, help="bootstrap resamples per F and seed")
    parser.add_argument("--jobs", type=int, default=2, help="processes the cities are dealt to (forked)")
    parser.add_argument("--bvae", default=shipped_model("bvae.pt"))
    parser.add_argument("--model", default=shipped_model("gmae.pt"))
    parser.add_argument("--json", default=str(ROOT / "out" / "eval" / "heldout.json"))
    parser.add_argument("--split", choices=("test", "val"), default="test",
                        help="the training cities' cells of the default list: test (the acceptance set) or "
                             "validation (for choosing settings); default %(default)s")
    args = parser.parse_args()
    cities = args.cities or default_cities(args.split)
    options = {"bvae": args.bvae, "model": args.model, "fractions": args.fractions, "seeds": args.seeds,
               "methods": args.methods}
    started = time.monotonic()
    jobs = max(1, min(args.jobs, len(cities)))
    arrays: Dict[str, np.ndarray] = {}
    for part in forked_map(lambda specs: run_cities(specs, options), [cities[k::jobs] for k in range(jobs)]):
        arrays.update(part)
    groups: Dict[str, List[str]] = {}
    for spec in cities:
        city, _, split = spec.partition(":")
        groups.setdefault(TEST_GROUP if split else city, []).append(city)
    first, results = args.methods[0], {}
    print(f"Scored: every well-mapped block of each held-out city; `{TEST_GROUP}`: the {args.split} cells of "
          + ", ".join(groups.get(TEST_GROUP, [])) + f". {args.seeds} seeds; means over the seeds. "
          f"Interval: 2.5 / 97.5 % of {first} minus the method over {args.resamples} resamples of the cells per "
          "seed (paired); `better`: the interval lies below 0 (the first method better), `worse`: above it.")
    for group, members in groups.items():
        for fraction in args.fractions:
            print(f"\n### {group}, prior fraction {fraction:g}\n")
            print_header(["method", "|cts| (sd)", *KEYS] + [f"{m} {first} - method [95 %]" for m, _ in COMPARED])
            for method in args.methods:
                rows = [dict(zip(KEYS, r)) for m in members for r in arrays[f"{m}/run/{fraction:g}/{method}"].tolist()]
                summary = summarise(rows)
                if method != first:
                    differences = np.concatenate([bootstrap(
                        [{k: (arrays[f"{m}/{fraction:g}/{seed}/{k}/cells"],
                              (arrays[f"{m}/{fraction:g}/{seed}/{k}/terms"],
                               layouts_of(arrays, f"{m}/{fraction:g}/{seed}/{k}", "made"),
                               layouts_of(arrays, f"{m}/{fraction:g}/{seed}/{k}", "real")))
                          for k in (first, method)} for m in members],
                        first, method, args.resamples, seed) for seed in range(args.seeds)])
                    summary["interval"] = {name: np.percentile(differences[:, k], [2.5, 97.5]).tolist()
                                           for k, (name, _) in enumerate(COMPARED)}
                results[f"{group}/{fraction:g}/{method}"] = {"summary": summary, "runs": rows}
                verdicts = []
                for name, digits in COMPARED:
                    if method == first:
                        verdicts.append("-")
                        continue
                    low, high = summary["interval"][name]
                    word = "better" if high < 0 else "worse" if low > 0 else "undecided"
                    verdicts.append(f"[{low:+.{digits}f}, {high:+.{digits}f}] {word}")
                print(f"| {method} | {summary['abs_cts']:.3f} ({summary['abs_cts_std']:.3f}) | " + " | ".join(
                    f"{summary[k]:.3f}" if k != "n_blocks_scored" else f"{summary[k]:.0f}" for k in KEYS)
                    + " | " + " | ".join(verdicts) + " |", flush=True)
    print(f"\n### Heights from roads (F = 0, {first}), where the city has real heights\n")
    print_header(["city", "scored", "real buildings", "real mean m", "generated mean m", "ratio", "real p5-p95 m",
                  "generated p5-p95 m", "spread covered"])
    heights = {}
    for group, members in groups.items():
        for city in members:
            real, made = arrays[f"{city}/heights_real"], arrays[f"{city}/heights_generated"]
            if len(real) < 20 or len(made) == 0:
                continue
            r5, r95 = np.percentile(real, [5, 95])
            g5, g95 = np.percentile(made, [5, 95])
            covered = max(0.0, min(r95, g95) - max(r5, g5)) / max(r95 - r5, 1e-9)
            heights[city] = {"scored": "all" if group == city else args.split, "real_n": len(real),
                             "real_mean": float(real.mean()), "generated_mean": float(made.mean()),
                             "real_p5_p95": [float(r5), float(r95)], "generated_p5_p95": [float(g5), float(g95)],
                             "spread_covered": covered}
            print(f"| {city} | {heights[city]['scored']} | {len(real)} | {real.mean():.1f} | {made.mean():.1f} | "
                  f"{made.mean() / real.mean():.2f} | {r5:.1f}-{r95:.1f} | {g5:.1f}-{g95:.1f} | {covered:.2f} |")
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    with open(args.json, "w", encoding="utf-8") as handle:
        json.dump({"seconds": round(time.monotonic() - started, 1), "bvae": args.bvae, "model": args.model,
                   "cities": cities, "seeds": args.seeds, "resamples": args.resamples, "results": results,
                   "heights": heights}, handle, indent=1)
    print(f"\n{len(results)} settings in {time.monotonic() - started:.0f} s; {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
