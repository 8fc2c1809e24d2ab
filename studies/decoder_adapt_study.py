"""Does fine-tuning the block VAE's decoder on a city's known blocks help its completion? (docs/adapt.md,
"Tried and not kept")

Usage: /usr/bin/python3 studies/decoder_adapt_study.py [--cities porto taipei ...] [--share 0.5] [--seeds 2]
       [--epochs 20] [--lr 1e-4] [--resamples 400] [--json OUT]

The partial-city protocol of ``make adapt-bench`` (``scripts/adapt_bench.py``): each held-out city with the
westmost ``share`` of its 1 km cells holding well-mapped buildings hidden. The decoder (everything after the
latent: slot codes, graph layers, heads; the encoder and so every code unchanged) is fine-tuned on the
city's known occupied blocks, decoding their DIM-Q codes (what generation decodes) to their real layouts
with the training's reconstruction loss; a fifth of them held aside stop it early. Then the city is
completed with the shipped GMAE and the default code pool, decoded by the shipped and by the adapted
decoder, and scored on the hidden blocks (|CTS|, WD-5D, WD-CO; paired cell bootstrap, adapted minus
shipped: below 0, the adapted decoder better).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path
from typing import Dict

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))


def decoder_parameters(model):
    """The parameters that act after the latent (the encoder's and the shared slot embedding left out)."""
    encoder = {id(p) for part in (model.encode_in, model.encoder, model.to_latent, model.condition)
               for p in part.parameters()}
    encoder.add(id(model.slot_embedding))
    if hasattr(model, "slot_out"):
        encoder |= {id(p) for p in model.slot_out.parameters()}
    return [p for p in model.parameters() if id(p) not in encoder]


def adapt_decoder(partial, bvae, seed: int, epochs: int, lr: float) -> Dict:
    """A copy of ``bvae`` whose decoder is fine-tuned on ``partial``'s known occupied blocks, and a record."""
    import torch
    from engine.models.bvae import reconstruction_loss
    from engine.models.bvae_data import encode_graphs, trainable_blocks
    from engine.models.bvae_model import encode_all, to_tensors
    started = time.monotonic()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    blocks = np.intersect1d(trainable_blocks(partial), np.flatnonzero(partial.n_buildings_per_block > 0))
    arrays = encode_graphs([partial], bvae.codec, seed=seed, blocks=[blocks])
    index = np.arange(len(arrays))
    mu, _ = encode_all(bvae.model, arrays, index, bvae.norm, bvae.codec)
    z = bvae.dimq.dequantise(bvae.dimq.quantise(mu)).astype(np.float32)
    order = rng.permutation(len(index))
    aside, train = order[:max(1, len(order) // 5)], order[max(1, len(order) // 5):]
    adapted = copy.copy(bvae)
    adapted.model = copy.deepcopy(bvae.model)
    model = adapted.model
    params = decoder_parameters(model)
    optimiser = torch.optim.AdamW(params, lr=lr, weight_decay=1e-5)

    def loss_of(part, train_mode: bool):
        t = to_tensors(arrays, part, bvae.norm, bvae.codec)
        model.train(train_mode)
        cond = model.condition(t["mask"], t["frame"])
        out = model.decode(torch.from_numpy(z[part]), cond)
        return reconstruction_loss(model.config, out, t)

    with torch.no_grad():
        before = float(loss_of(aside, False))
    best, best_state, history = before, copy.deepcopy(model.state_dict()), []
    for epoch in range(epochs):
        for start in range(0, len(train), 32):
            loss = loss_of(train[start:start + 32], True)
            optimiser.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 5.0)
            optimiser.step()
        train = train[rng.permutation(len(train))]
        with torch.no_grad():
            value = float(loss_of(aside, False))
        history.append(value)
        if value < best:
            best, best_state = value, copy.deepcopy(model.state_dict())
    model.load_state_dict(best_state)
    model.train(False)
    return {"bvae": adapted, "blocks": int(len(index)), "aside_before": before, "aside_after": best,
            "history": history, "seconds": round(time.monotonic() - started, 1)}


def main() -> int:
    from adapt_bench import hidden_part, without_buildings
    from heldout_eval import COMPARED, block_terms, bootstrap
    from prepare_cities import HELDOUT_CITIES
    from engine.common.resources import shipped_model
    from engine.common.runtime import use_threads
    from engine.evaluation.evaluate import evaluate_layout
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.graph.graph_file import read_city_graph
    from engine.models.bvae_data import split_cells
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cities", nargs="+", default=list(HELDOUT_CITIES))
    parser.add_argument("--share", type=float, default=0.5)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--resamples", type=int, default=400)
    parser.add_argument("--json", default=str(ROOT / "out" / "eval" / "decoder_adapt.json"))
    args = parser.parse_args()
    use_threads()
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    results = []
    print("| city | hidden blocks (cells) | aside loss before -> after (seconds) | row | |CTS| | WD-5D | WD-CO | "
          "adapted minus shipped: 95 % intervals of |CTS| / WD-5D / WD-CO |")
    print("|---|---|---|---|---|---|---|---|")
    for city in args.cities:
        graph = read_city_graph(str(ROOT / "out" / "cities" / f"{city}.gpkg"))
        cells = split_cells(graph.centroids)
        hidden = hidden_part(graph, args.share)
        partial = without_buildings(graph, hidden)
        runs, records = [], []
        for seed in range(args.seeds):
            record = adapt_decoder(partial, bvae, seed, args.epochs, args.lr)
            records.append({k: v for k, v in record.items() if k != "bvae"})
            run = {}
            for name, model in (("shipped", bvae), ("adapted decoder", record["bvae"])):
                layout = complete_city(partial, model, gmae, GenerationOptions(keep_existing=True, seed=seed))
                generated = {int(b): True for b in layout.generated_blocks if hidden[b]}
                blocks = np.array(sorted(generated), dtype=np.int64)
                metrics = evaluate_layout(graph, list(zip(layout.footprints, layout.block, layout.height)), generated)
                run[name] = {"metrics": metrics, "blocks": blocks, "parts": block_terms(graph, layout, blocks)}
            runs.append(run)
        draws = np.concatenate([bootstrap([{m: (cells[r[m]["blocks"]], r[m]["parts"]) for m in r}],
                                          "adapted decoder", "shipped", args.resamples, seed)
                                for seed, r in enumerate(runs)])
        ci = [[float(v) for v in np.percentile(draws[:, k], [2.5, 97.5])] for k in range(len(COMPARED))]
        summary = {"city": city, "share": args.share, "hidden_blocks": int(hidden.sum()),
                   "hidden_cells": int(len(np.unique(cells[hidden]))), "adapt": records, "ci95": ci, "rows": {}}
        loss = " / ".join(f"{r['aside_before']:.3f} -> {r['aside_after']:.3f} ({r['seconds']:g} s)" for r in records)
        for name in ("shipped", "adapted decoder"):
            row = {k: float(np.mean([abs(r[name]["metrics"][k]) if k == "cts" else r[name]["metrics"][k]
                                     for r in runs])) for k in ("cts", "wd_5d", "wd_co")}
            summary["rows"][name] = row
            intervals = " / ".join(f"{lo:+.3f} to {hi:+.3f}" for lo, hi in ci) if name != "shipped" else "-"
            print(f"| {city} | {summary['hidden_blocks']} ({summary['hidden_cells']}) | {loss} | {name} | "
                  f"{row['cts']:.3f} | {row['wd_5d']:.4f} | {row['wd_co']:.2f} | {intervals} |", flush=True)
        results.append(summary)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
