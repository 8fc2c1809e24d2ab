"""Write the GMAE model card (markdown on stdout) from the model file and the held-out benchmark.

Usage: /usr/bin/python3 scripts/gmae_card.py resources/models/gmae.pt out/eval/heldout.json > resources/models/gmae.md
"""

from __future__ import annotations

import json
import math
import os
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("cts", "ct_real", "ct_gen", "wd_5d", "wd_co", "overlap_pct", "out_block_pct", "n_blocks_scored")


#: columns given with the standard deviation over the generation seeds beside the mean
SPREAD = ("abs_cts", "wd_5d", "wd_co")


sys.path.insert(0, str(ROOT / "scripts"))
from heldout_eval import COMPARED  # noqa: E402  (the metrics the benchmark's paired bootstrap compares)


def held_out_rows(results: dict) -> str:
    """One markdown row per (group, prior fraction, method) of ``heldout_eval.py``'s JSON: means over the
    seeds, for ``SPREAD`` their standard deviation in brackets, and the bootstrap interval of the first
    method minus this one."""
    rows = []
    for key, entry in results.items():
        group, fraction, method = key.split("/")
        mean, runs = entry["summary"], entry["runs"]

        def cell(name: str) -> str:
            if name == "n_blocks_scored":
                return f"{mean[name]:.0f}"
            digits = 4 if name == "wd_5d" else 3
            if name not in SPREAD:
                return f"{mean[name]:.{digits}f}"
            values = [abs(r["cts"]) if name == "abs_cts" else r[name] for r in runs]
            return f"{mean[name]:.{digits}f} ({statistics.pstdev(values):.{digits}f})"
        intervals = [verdict(mean.get("interval", {}).get(name), digits) for name, digits in COMPARED]
        rows.append(f"| {group} | {fraction} | {method} | " + " | ".join(cell(k) for k in ("abs_cts", "wd_5d", "wd_co",
                                                                                      "overlap_pct", "n_blocks_scored"))
                    + " | " + " | ".join(intervals) + " |")
    return "\n".join(rows)


def verdict(interval, digits: int) -> str:
    """``[low, high]`` of first minus other and what it says (``-`` for the first method itself)."""
    if interval is None:
        return "-"
    low, high = interval
    word = "**better**" if high < 0 else "worse" if low > 0 else "undecided"
    return f"[{low:+.{digits}f}, {high:+.{digits}f}] {word}"


def comparisons(results: dict) -> str:
    """The acceptance count: of every (group, F, metric, baseline), how often the first method is better
    (interval below 0) and how often worse (above 0)."""
    better = worse = total = 0
    for entry in results.values():
        for interval in entry["summary"].get("interval", {}).values():
            total += 1
            better += interval[1] < 0
            worse += interval[0] > 0
    return (f"{better} of {total} comparisons better with a 95 % interval excluding 0 "
            f"({100 * better / max(total, 1):.0f} %; the acceptance asks for two thirds), {worse} worse")


def test_cells(cities) -> str:
    """The benchmark's words for the training cities whose test cells it scored, if any."""
    tested = [c.split(":")[0] for c in cities if ":" in c]
    return f" or of the **test cells** of the training cities ({', '.join(tested)}; pooled)" if tested else ""


def heights_rows(heights: dict) -> str:
    return "\n".join(f"| {city} | {h['scored']} | {h['real_n']} | {h['real_mean']:.1f} | {h['generated_mean']:.1f} | "
                     f"{h['generated_mean'] / h['real_mean']:.2f} | {h['real_p5_p95'][0]:.1f}-{h['real_p5_p95'][1]:.1f} | "
                     f"{h['generated_p5_p95'][0]:.1f}-{h['generated_p5_p95'][1]:.1f} | {h['spread_covered']:.2f} |"
                     for city, h in heights.items())


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.generation.options import CANDIDATES
    from engine.models.gmae_model import load_gmae
    same_candidates = " (the pool's candidates: the pool without the GMAE's choice)" if CANDIDATES == 4 else ""
    model_path, heldout_path = sys.argv[1], sys.argv[2]
    model = load_gmae(model_path)
    meta, config = model.meta, model.config
    heldout = json.load(open(heldout_path, encoding="utf-8"))
    last = meta["history"][-1]
    print(f"""# Model card: GMAE `{os.path.basename(model_path)}`

The city-scale graph masked autoencoder of COHO: {config.layer.upper()} encoder of depth {config.depth} (hidden
{config.hidden}, {config.heads} heads, attention biased by the centroid distance of each edge, dropout
{config.dropout}) over the city graph, MLP decoder to {config.dims} x {config.levels} logits (the block VAE's
DIM-Q codes). Made by `make train-gmae` (part of `make train`); CPU only. The file also holds the training
blocks' shape features and codes ({len(model.bank.s)} blocks), which the `copy` baseline copies from, and the
identity of the block VAE that made the codes (`bvae_sha256`: {model.bvae_sha256 or 'not recorded'},
the sha256 of its weights, bins and configs), which `generate` and `probe` check: they refuse another block VAE.

* **Data**: {", ".join(meta["cities"])} (© OpenStreetMap contributors, ODbL 1.0), every block coded by the
  shipped block VAE; training targets are the blocks of the training cells (the same spatial split as the
  BVAE), masked with a ratio from N(0.55, 0.25) truncated to [{meta["train"].get("mask_low", 0.5):g}, {meta["train"].get("mask_high", 1.0):g}], in communities of
  {meta["train"]["radius_m"]:g} m around random centre blocks, {meta["train"]["batch"]} communities a step; in each batch
  {100 * meta["train"]["isolate"]:.0f} % of the blocks lose their edges (so the model also predicts from shape alone).
* **Command**: `make train-gmae` (`python3 -m engine train-gmae ... --steps {meta["train"]["steps"]} --seed {meta["train"]["seed"]}
  --weight-decay {meta["train"]["weight_decay"]:g} --isolate {meta["train"]["isolate"]:g}`), {meta.get("processes", 1)} process(es).
* **Training**: {meta["train"]["steps"]} steps, {meta["seconds"]} s on 2 CPU cores; cross-entropy on masked codes:
  last training {last["train_ce"]:.3f}, best validation {meta["best_val_ce"]:.3f} (uniform guessing: {math.log(config.levels):.3f},
  {100 * (1 - meta["best_val_ce"] / math.log(config.levels)):.1f} % below it);
  the weights of the best validation step are kept. Log: `out/train/gmae_log.jsonl`.

## Held-out cities (`make heldout`: `scripts/heldout_eval.py`, {heldout["seeds"]} seed{"" if heldout["seeds"] == 1 else "s"})

Generation of the whole city with a random share F of its occupied blocks kept as priors; scored are the
generated blocks among every well-mapped block of a **held-out city** (never trained on by either model:
{", ".join(c for c in heldout["cities"] if ":" not in c)}){test_cells(heldout["cities"])}. Means over the seeds (for |CTS|,
WD-5D and WD-CO their standard deviation over the seeds in brackets); metrics as defined in
`docs/metrics.md`; every method tidied (`docs/gmae.md`). `gmae_pool` is what `generate` does by default:
each accepted block takes the most likely real code of the {CANDIDATES} known blocks most similar in shape;
`gmae_pool_T1` the same in one step. The intervals: 2.5 / 97.5 % of `gmae_pool` minus the row's method
over {heldout["resamples"]} paired resamples of the scored 1 km cells per seed; **better** where the
interval lies below 0.

{comparisons(heldout["results"])}.

| group | F | method | abs cts (sd) | wd_5d (sd) | wd_co (sd) | overlap_pct | blocks scored | abs cts: pool - method | wd_5d | wd_co |
|---|---|---|---|---|---|---|---|---|---|---|
{held_out_rows(heldout["results"])}

### Heights from roads (F = 0, `gmae_pool`), where the city has real heights

| city | scored | real buildings | real mean m | generated mean m | ratio | real p5-p95 m | generated p5-p95 m | spread covered |
|---|---|---|---|---|---|---|---|---|
{heights_rows(heldout["heights"])}
""")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
