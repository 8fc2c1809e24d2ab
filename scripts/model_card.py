"""Write the model card of a trained block VAE (markdown on stdout) from its file and its evaluations.

Usage: /usr/bin/python3 scripts/model_card.py MODEL.pt QUEENS_EVAL.json ALL_EVAL.json > MODEL.md
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct")
PAPER = {  # COHO Tab. 2, all in %
    "bvae": (0.17, 0.28, 1.00, 0.71, 0.006, 0.04), "dimq_l5": (0.28, 0.62, 7.71, 16.20, 25.0, 14.68),
    "dimq_l10": (0.56, 0.28, 5.73, 4.48, 8.33, 4.58), "dimq_l20": (0.11, 0.01, 3.50, 0.89, 0.006, 0.12),
    "dimq_l30": (0.17, 0.01, 2.68, 0.78, 0.005, 0.15), "kmeans": (2.90, 0.02, 20.98, 17.85, 50.01, 16.23),
    "vq": (3.02, 0.55, 3.75, 5.78, 0.07, 0.60),
}
ORDER = ("bvae", "dimq_l5", "dimq_l10", "dimq_l20", "dimq_l20_tidied", "dimq_l30", "bvae_refined", "dimq_l20_refined",
         "kmeans", "vq")


def table(results: dict) -> str:
    lines = ["| row | " + " | ".join(KEYS) + " | blocks | paper (same columns) |", "|---" * (len(KEYS) + 3) + "|"]
    for name in sorted(results, key=lambda n: ORDER.index(n) if n in ORDER else len(ORDER)):
        row = results[name]
        paper = " / ".join(f"{v:g}" for v in PAPER.get(name, ())) or "-"
        lines.append(f"| {name} | " + " | ".join(f"{row[k]:.2f}" for k in KEYS) + f" | {row['n_test_blocks']} | {paper} |")
    return "\n".join(lines)


def threads(meta: dict) -> str:
    """How many torch threads trained the model, in words (older files do not say: then both cores)."""
    count = meta["train"].get("threads", 2)
    return "one torch thread" if count == 1 else f"{count} torch threads"


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.train_bvae import REFINE_STEPS, load_model
    model_path, queens_path, all_path = sys.argv[1:4]
    refine_steps = json.load(open(queens_path)).get("bvae_refined", {}).get("refine_steps", REFINE_STEPS)
    loaded = load_model(model_path)
    meta = loaded.meta
    history = meta["history"]
    size = os.path.getsize(model_path) / 1e6
    print(f"""# Model card: block VAE `{os.path.basename(model_path)}`

The block-level VAE (BVAE) of COHO with its DIM-Q codebook: a block's buildings (the codec's
{loaded.codec.rows} x {loaded.codec.cols} slot grid, {loaded.codec.columns} columns) to a {loaded.model.config.latent}-d latent and back,
conditioned on the block's shape. Made by `make train`; CPU only.

* **Data**: real OpenStreetMap extracts from `../shared/data/raw`, prepared by `scripts/prepare_cities.py`:
  {", ".join(meta["cities"])}. Blocks that hold buildings or are known to be empty, not cut by the data extent.
  Spatial split by whole 1 km cells per city, seed {meta["train"]["seed"]}: {meta["train_blocks"]} training and
  {meta["val_blocks"]} validation blocks; the test cells are the rows below.
* **Command**: `make train` (`python3 -m engine train-bvae ... --epochs {meta["train"]["epochs"]} --seed {meta["train"]["seed"]}`).
* **Model**: {json.dumps(loaded.model.config.as_dict())}; {sum(p.numel() for p in loaded.model.parameters()):,} parameters;
  file {size:.1f} MB (weights, normaliser, DIM-Q bins at L = {loaded.dimq.levels}, {len(loaded.sigma_bank)} training sigmas).
* **Training**: {len(history)} epochs, {meta.get("seconds", history[-1]["seconds"])} s on 2 CPU cores, {threads(meta)}; best validation loss
  {meta["best_val_total"]:.3f}. Loss log: `out/train/bvae_log.jsonl`.
* **Licence of the data it learned from**: © OpenStreetMap contributors, ODbL 1.0.

## Held-out Queens blocks (the acceptance set)

{table(json.load(open(queens_path)))}

## Held-out blocks of every training city

{table(json.load(open(all_path)))}

Metrics as defined in `docs/metrics.md`, against the real buildings of each block (codec losses included).
`dimq_lL` rows decode the de-quantised mu plus a training sigma times standard normal noise (COHO's sampling);
`dimq_l{loaded.dimq.levels}_tidied` is that row with the footprints as generation writes them (moved inside or cut to the block,
overlaps removed); every other row is the decoder's output untidied (overlapping neighbours of a grid row
moved apart along the axis since version 0.5.0, `docs/codec.md`). `bvae_refined` and
`dimq_l{loaded.dimq.levels}_refined` start from mu refined by {refine_steps} Adam steps through the frozen decoder
(`refine_mu`: how much the encoder leaves on the table; the GMAE's codes are not refined, `docs/bvae.md`).
""")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
