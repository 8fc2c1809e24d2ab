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


def held_out_rows(results: dict) -> str:
    """One markdown row per (city, prior fraction, method) of ``heldout_eval.py``'s JSON: means over the
    seeds, and for ``SPREAD`` their standard deviation in brackets."""
    rows = []
    for key, entry in results.items():
        city, fraction, method = key.split("/")
        mean, runs = entry["summary"], entry["runs"]

        def cell(name: str) -> str:
            if name == "n_blocks_scored":
                return f"{mean[name]:.0f}"
            digits = 4 if name == "wd_5d" else 3
            if name not in SPREAD:
                return f"{mean[name]:.{digits}f}"
            values = [abs(r["cts"]) if name == "abs_cts" else r[name] for r in runs]
            return f"{mean[name]:.{digits}f} ({statistics.pstdev(values):.{digits}f})"
        rows.append(f"| {city} | {fraction} | {method} | " + " | ".join(cell(k) for k in ("abs_cts",) + KEYS) + " |")
    return "\n".join(rows)


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.layout import CANDIDATES
    from engine.train_gmae import load_gmae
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
  last training {last["train_ce"]:.3f}, best validation {meta["best_val_ce"]:.3f} (uniform guessing: {math.log(config.levels):.3f});
  the weights of the best validation step are kept. Log: `out/train/gmae_log.jsonl`.

## Held-out test cells (`make heldout`: `scripts/heldout_eval.py`, {len(next(iter(heldout["results"].values()))["runs"])} seeds)

Generation of the whole city with a random share F of its occupied blocks kept as priors; only generated
blocks inside the held-out test cells (never seen in training, by either model) are scored. Means over the
seeds (for |CTS|, WD-5D and WD-CO their standard deviation over the seeds in brackets); metrics as
defined in `docs/metrics.md`; every method tidied (`docs/gmae.md`) except `gmae_raw`.
`gmae`, `gmae_T1` and `gmae_raw` draw every code dimension's bin (COHO); `gmae_pool`, what `generate` does by
default, gives each accepted block the most likely real code of the {CANDIDATES} known blocks most similar in
shape (`layout.CANDIDATES`, chosen on the validation cells); `gmae_pool_T1` the same in one step; `copy_K4`
one of its 4 shape-nearest known blocks at random{same_candidates}.

| city | F | method | abs cts (sd) | {" | ".join(k + " (sd)" if k in SPREAD else k for k in KEYS)} |
|---|---|---|---|{"---|" * len(KEYS)}
{held_out_rows(heldout["results"])}
""")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
