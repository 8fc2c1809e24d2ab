"""Write the model card of a trained block VAE (markdown on stdout) from its file and its evaluations.

Usage: /usr/bin/python3 scripts/model_card.py MODEL.pt TEST_EVAL.json HELDOUT_EVAL.json BLOCKS.npz > MODEL.md

TEST_EVAL: ``bvae-eval`` of the training cities' test cells; HELDOUT_EVAL: ``bvae-eval --split all`` of the
held-out cities; BLOCKS: the training run's block cache (``train-bvae --dataset``), for the blocks per city
and split.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct")
PAPER = {  # COHO Tab. 2, all in %
    "bvae": (0.17, 0.28, 1.00, 0.71, 0.006, 0.04), "dimq_l5": (0.28, 0.62, 7.71, 16.20, 25.0, 14.68),
    "dimq_l10": (0.56, 0.28, 5.73, 4.48, 8.33, 4.58), "dimq_l20": (0.11, 0.01, 3.50, 0.89, 0.006, 0.12),
    "dimq_l30": (0.17, 0.01, 2.68, 0.78, 0.005, 0.15), "kmeans": (2.90, 0.02, 20.98, 17.85, 50.01, 16.23),
    "vq": (3.02, 0.55, 3.75, 5.78, 0.07, 0.60),
}
ORDER = ("codec", "bvae", "dimq_l5", "dimq_l10", "dimq_l20", "dimq_l20_tidied", "dimq_l30", "bvae_refined", "dimq_l20_refined",
         "kmeans", "vq")


def table(results: dict) -> str:
    lines = ["| row | " + " | ".join(KEYS) + " | blocks | paper (same columns) |", "|---" * (len(KEYS) + 3) + "|"]
    for name in sorted(results, key=lambda n: ORDER.index(n) if n in ORDER else len(ORDER)):
        row = results[name]
        paper = " / ".join(f"{v:g}" for v in PAPER.get(name, ())) or "-"
        lines.append(f"| {name} | " + " | ".join(f"{row[k]:.2f}" for k in KEYS) + f" | {row['n_test_blocks']} | {paper} |")
    return "\n".join(lines)


#: the block VAE's acceptance on the test cells (dimq_l20): the most error it may add to the codec's own round
#: trip (Pos-E, Ct-E, Cov-E), and the most raw Overlap and Out-Blk (all %); on the held-out cities no figure
#: may be more than twice its test-cell value
ADDED_LIMITS = {"pos_err_pct": 3.5, "count_err_pct": 1.5, "coverage_err_pct": 5.0}
RAW_LIMITS = {"overlap_pct": 0.5, "out_block_pct": 1.0}


def added_table(results: dict) -> str:
    """Each row's error added to the codec's round trip, with its 95 % cell-bootstrap interval."""
    lines = ["| row | " + " | ".join(KEYS) + " |", "|---" * (len(KEYS) + 1) + "|"]
    for name in sorted(results, key=lambda n: ORDER.index(n) if n in ORDER else -1):
        if name != "codec":
            lines.append(f"| {name} | " + " | ".join("{:.2f} [{:.2f}, {:.2f}]".format(*results[name]["added"][k])
                                                     for k in KEYS) + " |")
    return "\n".join(lines)


def city_table(results: dict, row: str) -> str:
    """``row``'s metrics per city (and the codec's, the floor), e.g. of the held-out cities."""
    lines = ["| city | " + " | ".join(KEYS) + " | codec round trip (same columns) |", "|---" * (len(KEYS) + 2) + "|"]
    for city, values in results[row]["by_city"].items():
        floor = results["codec"]["by_city"][city]
        lines.append(f"| {city} | " + " | ".join(f"{values[k]:.2f}" for k in KEYS) + " | "
                     + " / ".join(f"{floor[k]:.2f}" for k in KEYS) + " |")
    return "\n".join(lines)


def acceptance(test: dict, heldout: dict, row: str) -> str:
    """The acceptance points of the block VAE, each with its measured value and whether it holds."""
    lines = ["| point | measured | limit | holds |", "|---|---|---|---|"]
    for key, limit in ADDED_LIMITS.items():
        value = test[row]["added"][key][0]
        lines.append(f"| test cells, {key} added | {value:.2f} | {limit} | {'yes' if value <= limit else 'no'} |")
    for key, limit in RAW_LIMITS.items():
        value = test[row][key]
        lines.append(f"| test cells, raw {key} | {value:.2f} | {limit} | {'yes' if value <= limit else 'no'} |")
    for city, values in heldout[row]["by_city"].items():
        worst = max(KEYS, key=lambda k: values[k] / max(test[row][k], 1e-9))
        ratio = values[worst] / max(test[row][worst], 1e-9)
        lines.append(f"| {city}: largest ratio to the test cells ({worst}) | {ratio:.2f} | 2 | "
                     f"{'yes' if ratio <= 2 else 'no'} |")
    return "\n".join(lines)


def split_counts(blocks_path: str) -> str:
    """Blocks that hold buildings per city and split (train / validation / test / not well mapped)."""
    from engine.models.bvae_data import BlockArrays
    arrays = BlockArrays.load(blocks_path)
    occupied = arrays.slots[..., 0].sum(1) > 0
    lines = ["| city | training | validation | test | not well mapped (context only) |", "|---|---|---|---|---|"]
    totals = np.zeros(4, dtype=int)
    for c, city in enumerate(arrays.cities):
        counts = np.array([int(((arrays.city == c) & occupied & (arrays.split == s)).sum()) for s in (0, 1, 2, -1)])
        totals += counts
        lines.append(f"| {city} | " + " | ".join(map(str, counts)) + " |")
    lines.append("| **all** | " + " | ".join(f"**{n}**" for n in totals) + " |")
    cities = int(sum(((arrays.city == c) & occupied & (arrays.split == 0)).any() for c in range(len(arrays.cities))))
    return (f"Training cells: {totals[0]} blocks with buildings ({totals[0]} blocks) from {cities} cities.\n\n"
            + "\n".join(lines))


def threads(meta: dict) -> str:
    """How many torch threads trained the model, in words (older files do not say: then both cores)."""
    count = meta["train"].get("threads", 2)
    return "one torch thread" if count == 1 else f"{count} torch threads"


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.models.bvae_model import REFINE_STEPS, load_model
    model_path, test_path, heldout_path, blocks_path = sys.argv[1:5]
    test, heldout = json.load(open(test_path)), json.load(open(heldout_path))
    refine_steps = test.get("bvae_refined", {}).get("refine_steps", REFINE_STEPS)
    loaded = load_model(model_path)
    shipped = f"dimq_l{loaded.dimq.levels}"
    meta = loaded.meta
    history = meta["history"]
    size = os.path.getsize(model_path) / 1e6
    print(f"""# Model card: block VAE `{os.path.basename(model_path)}`

The block-level VAE (BVAE) of COHO with its DIM-Q codebook: a block's buildings (the codec's
{loaded.codec.rows} x {loaded.codec.cols} slot grid, {loaded.codec.columns} columns) to a {loaded.model.config.latent}-d latent and back,
conditioned on the block's shape. Made by `make train`; CPU only.

* **Data**: real OpenStreetMap extracts from `../shared/data/raw`, prepared by `scripts/prepare_cities.py`:
  {", ".join(meta["cities"])}. Blocks that hold buildings or are known to be empty, not cut by the data extent,
  in well-mapped 1 km cells (docs/city-graph.md, section 8). Spatial split by whole 1 km cells per city, seed
  {meta["train"]["seed"]}: {meta["train_blocks"]} training and {meta["val_blocks"]} validation blocks (with the
  known-empty ones; those with buildings per city below).
* **Command**: `make train` (`python3 -m engine train-bvae ... --epochs {meta["train"]["epochs"]} --seed {meta["train"]["seed"]}`).
* **Model**: {json.dumps(loaded.model.config.as_dict())}; {sum(p.numel() for p in loaded.model.parameters()):,} parameters;
  file {size:.1f} MB (weights, normaliser, DIM-Q bins at L = {loaded.dimq.levels}, {len(loaded.sigma_bank)} training sigmas).
* **Training**: {len(history)} epochs, {meta.get("seconds", history[-1]["seconds"])} s on 2 CPU cores, {threads(meta)}; best validation loss
  {meta["best_val_total"]:.3f}. Loss log: `out/train/bvae_log.jsonl`.
* **Licence of the data it learned from**: © OpenStreetMap contributors, ODbL 1.0.

## Blocks per city and split

{split_counts(blocks_path)}

Held out as whole cities, never trained on: {", ".join(heldout[shipped]["by_city"])} (docs/city-graph.md, section 8).

## Acceptance ({shipped})

{acceptance(test, heldout, shipped)}

## Test cells of the training cities ({test[shipped]["n_test_blocks"]} blocks, {test[shipped]["n_cells"]} cells)

{table(test)}

Added to the codec's own round trip of the same blocks (the `codec` row), with the 95 % interval of a paired
bootstrap over the cells ({test[shipped]["bootstrap_resamples"]} resamples):

{added_table(test)}

## Held-out cities ({heldout[shipped]["n_test_blocks"]} blocks, {heldout[shipped]["n_cells"]} cells)

{table(heldout)}

{shipped} per city:

{city_table(heldout, shipped)}

Added to the codec's round trip:

{added_table(heldout)}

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
