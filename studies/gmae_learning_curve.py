"""The GMAE's learning curve: how much it learns from how many training blocks, and what that does to the
layouts the code pool writes.

Usage: /usr/bin/python3 studies/gmae_learning_curve.py [--shares 0.25 0.5 1] [--seeds 0 1] [--steps 600]
       [--bvae MODEL] [--gmae MODEL] [--out out/study/learning_curve]   (city graphs from make cities)

Each run trains the GMAE as ``make train-gmae`` does (weight decay 0.01, isolation 0.1), but ``--steps``
steps, on a random share of each training city's 1 km training cells. Dropped training cells stay in the
graph as context with their codes visible, as priors are, and are never a target. Every run is scored by its validation cross-entropy on the training cities' validation batches (the same in every run),
and then, given the full code bank of the training cities (the pool's candidates the same in every run),
by |CTS| / WD-5D / WD-CO of ``gmae_pool`` on the validation cells of three cities (F = 0 and 0.5, 2 seeds),
with one torch thread as ``generate`` and ``heldout_eval.py`` score. The last row scores the shipped GMAE
the same way.

The table it reproduces: docs/gmae.md, "How much it learns from how much data".
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import List, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCORED = ("florence", "astana", "queens")
FRACTIONS = (0.0, 0.5)
SCORING_SEEDS = 2


def with_training_share(cities: Sequence, share: float, seed: int) -> List:
    """The cities with only a random ``share`` of each one's training cells left as training targets (the
    rest marked 3: neither training, validation nor test)."""
    from engine.models.bvae_data import TRAIN, split_cells
    rng = np.random.default_rng(100 + seed)
    kept = []
    for city in cities:
        cell = split_cells(city.centroids)
        training_cells = np.unique(cell[city.split == TRAIN])
        keep = rng.permutation(training_cells)[:max(1, int(round(share * len(training_cells))))]
        split = city.split.copy()
        split[(city.split == TRAIN) & ~np.isin(cell, keep)] = 3
        kept.append(dataclasses.replace(city, split=split))
    return kept


def main() -> int:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    from heldout_eval import city_cells, score_heldout, summarise
    from prepare_cities import TRAINING_CITIES
    from engine.models.bvae_data import TRAIN
    from engine.graph.graph_file import read_city_graph
    from engine.common.resources import shipped_model
    from engine.common.runtime import use_threads
    from engine.models.bvae_model import load_model
    from engine.models.gmae_batches import batches_loss
    from engine.training.train_gmae import GMAETrainConfig, train_gmae, validation_batches
    from engine.models.gmae_model import CodeBank, city_codes, load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shares", nargs="+", type=float, default=[0.25, 0.5, 1.0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--bvae", default=shipped_model("bvae.pt"))
    parser.add_argument("--gmae", default=shipped_model("gmae.pt"), help="the GMAE of the last row")
    parser.add_argument("--out", default=str(ROOT / "out" / "study" / "learning_curve"))
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    bvae = load_model(args.bvae)
    def codes_of(names: Sequence[str]) -> List:
        return [city_codes(read_city_graph(str(ROOT / "out" / "cities" / f"{name}.gpkg")), bvae) for name in names]

    base = codes_of(TRAINING_CITIES)
    bank = CodeBank.of(base)
    runs = [(f"share {share:g}", share, seed, with_training_share(base, share, seed))
            for share in args.shares for seed in args.seeds]
    runs += [("shipped", 1.0, 0, None)]
    scored = {name: city_cells(name, "val") for name in SCORED}
    columns = [f"{name}, F = {fraction:g}" for name in SCORED for fraction in FRACTIONS]
    print("| run | seed | training blocks | validation CE (best step) | " + " | ".join(columns)
          + " | mean abs CTS / WD-CO |")
    print("|---" * (len(columns) + 5) + "|")
    results = []
    for label, share, seed, cities in runs:
        if cities is None:
            path, cities = args.gmae, base
            meta = load_gmae(path).meta
        else:
            path = os.path.join(args.out, f"{label.replace(' ', '_').replace('+', 'plus')}_{seed}.pt")
            train = GMAETrainConfig(steps=args.steps, seed=seed, weight_decay=0.01, isolate=0.1, eval_every=50)
            meta = train_gmae(cities, bvae, path, train=train)
        use_threads()                                   # scored as generate scores (training set two threads)
        model = load_gmae(path)
        model.bank = bank
        best_step = min(meta["history"], key=lambda record: record["val_ce"])["step"]
        cells, summaries = [], []
        for name in SCORED:
            graph, val = scored[name]
            for fraction in FRACTIONS:
                summary = summarise([score_heldout(graph, bvae, model, fraction, s, "gmae_pool", val)
                                     for s in range(SCORING_SEEDS)])
                summaries.append(summary)
                cells.append(f"{summary['abs_cts']:.3f} / {summary['wd_5d']:.4f} / {summary['wd_co']:.2f}")
        blocks = sum(int((c.has_code & (c.split == TRAIN)).sum()) for c in cities)
        ce = batches_loss(model, validation_batches(base, GMAETrainConfig(seed=seed)))
        means = [float(np.mean([s[key] for s in summaries])) for key in ("abs_cts", "wd_co")]
        print(f"| {label} | {seed} | {blocks:,} | {ce:.3f} ({best_step}) | " + " | ".join(cells)
              + f" | {means[0]:.3f} / {means[1]:.2f} |", flush=True)
        results.append({"run": label, "share": share, "seed": seed, "training_blocks": blocks,
                        "validation_ce": ce, "best_step": best_step, "scores": dict(zip(columns, summaries))})
    with open(os.path.join(args.out, "learning_curve.json"), "w", encoding="utf-8") as handle:
        json.dump({"steps": args.steps, "guessing_ce": math.log(bvae.dimq.levels), "runs": results}, handle,
                  indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
