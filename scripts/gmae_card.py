"""Write the GMAE model card (markdown on stdout) from the model file and the Queens evaluations.

Usage: /usr/bin/python3 scripts/gmae_card.py resources/models/gmae.pt out/train > resources/models/gmae.md
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("cts", "ct_real", "ct_gen", "wd_5d", "wd_co", "overlap_pct", "out_block_pct", "n_blocks_scored")


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.train_gmae import load_gmae
    model_path, folder = sys.argv[1], sys.argv[2]
    model = load_gmae(model_path)
    meta = model.meta
    rows = []
    for method in ("gmae", "random"):
        for fraction in ("0.0", "0.5"):
            path = os.path.join(folder, f"eval_queens_{method}_{fraction}.json")
            if os.path.exists(path):
                r = json.load(open(path))
                rows.append(f"| {method} | {fraction} | " + " | ".join(
                    f"{r[k]:.3f}" if isinstance(r[k], float) else str(r[k]) for k in KEYS) + " |")
    ablation = []
    for label, name in (("T = 12, cosine", "gmae_0.0"), ("T = 1", "gmae_T1_cosine"), ("T = 12, linear", "gmae_T12_linear"),
                        ("T = 12, log", "gmae_T12_log")):
        path = os.path.join(folder, f"eval_queens_{name}.json")
        if os.path.exists(path):
            r = json.load(open(path))
            ablation.append(f"| {label} | " + " | ".join(
                f"{r[k]:.3f}" if isinstance(r[k], float) else str(r[k]) for k in KEYS) + " |")
    last = meta["history"][-1]
    print(f"""# Model card: GMAE `{os.path.basename(model_path)}`

The city-scale graph masked autoencoder of COHO: GAT encoder of depth {model.config.depth} (hidden
{model.config.hidden}, {model.config.heads} heads, attention biased by the centroid distance of each edge) over
the city graph, MLP decoder to {model.config.dims} x {model.config.levels} logits (the block VAE's DIM-Q codes).
Made by `make train-gmae` (part of `make train`); CPU only.

* **Data**: {", ".join(meta["cities"])} (© OpenStreetMap contributors, ODbL 1.0), every block coded by the
  shipped block VAE; training targets are the blocks of the training cells (the same spatial split as the
  BVAE), masked with a ratio from N(0.55, 0.25) truncated to [0.5, 1], in communities of
  {meta["train"]["radius_m"]:g} m around random centre blocks, {meta["train"]["batch"]} communities a step.
* **Training**: {meta["train"]["steps"]} steps, {meta["seconds"]} s on 2 CPU cores; cross-entropy on masked codes:
  last training {last["train_ce"]:.3f}, best validation {meta["best_val_ce"]:.3f} (uniform guessing: {__import__("math").log(model.config.levels):.3f}).
  Log: `out/train/gmae_log.jsonl`.

## Queens (the test: every generated block that is known in the real city)

`python3 -m engine generate out/cities/queens.gpkg --method M --prior-fraction F` then
`python3 -m engine evaluate`; F = 0 is generation from roads alone, F = 0.5 keeps half the occupied
blocks as priors. Metrics as defined in `docs/metrics.md`. Queens is also a training city: this measures
fit, not generalisation.

| method | prior fraction | {" | ".join(KEYS)} |
|---|---|{"---|" * len(KEYS)}
{chr(10).join(rows)}

## Schedule ablation (Queens from roads alone, F = 0)

| schedule | {" | ".join(KEYS)} |
|---|{"---|" * len(KEYS)}
{chr(10).join(ablation)}

With this first model the schedule does not pay off: one step gives a CTS nearer 0 and a smaller WD-CO
than twelve. A likely reason, not tested: the predictions are weak (validation cross-entropy 2.81 against
3.00 for guessing), so later blocks are conditioned on poor early guesses.
""")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
