"""A study: fine-tune the block VAE's decoder on de-quantised codes, the way generation decodes them.

Usage: OPENBLAS_CORETYPE=SkylakeX /usr/bin/python3 studies/bvae_dimq_finetune.py [--model M] [--epochs E]
       [--lr LR] [--threads N] [-o OUT.pt] [--log LOG.jsonl]
The encoder, the condition and the DIM-Q bins stay as they are (so every block keeps its code and the GMAE
trained on them stays valid); only the decoder learns, from z = de-quantised mu plus a training sigma times
noise. Reads the training cities of ``make train`` (out/cities/*.gpkg, cached in out/train/blocks.npz).

The table it reproduces: docs/bvae.md, "Tried and not kept" (the decoder fine-tuned on de-quantised codes).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Dict, Optional, TextIO

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from engine.models.bvae import reconstruction_loss  # noqa: E402
from engine.models.bvae_data import TRAIN, VAL, BlockArrays, encode_graphs  # noqa: E402
from engine.graph.graph_file import read_city_graph  # noqa: E402
from engine.models.dimq import sigma_noise  # noqa: E402
from engine.common.progress import ProgressCallback, silent  # noqa: E402
from prepare_cities import TRAINING_CITIES as CITIES  # noqa: E402
from engine.training.train_bvae import set_determinism  # noqa: E402
from engine.models.bvae_model import (LoadedBVAE, calibrate_threshold, encode_all, load_model, save_model,
                                      to_tensors)



#: ``finetune_decoder``: the parts of the model that decode (the encoder, the condition and the slot
#: embedding, which the encoder reads too, stay frozen, so every block keeps its mu and its code)
DECODER_PARTS = ("slot_in", "decoder", "exists_head", "continuous_head", "shape_head", "height_head")


def dequantised_noisy(loaded: LoadedBVAE, mu: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """What generation decodes for blocks of these mu: the de-quantised code plus a training sigma times
    standard normal noise (float32)."""
    dimq = loaded.dimq
    z = dimq.dequantise(dimq.quantise(mu))
    return (z + sigma_noise(loaded.sigma_bank, len(mu), rng)).astype(np.float32)


def finetune_decoder(loaded: LoadedBVAE, arrays: BlockArrays, output: str, epochs: int = 20, lr: float = 5e-4,
                     seed: int = 0, threads: int = 1, batch: int = 64, log: Optional[TextIO] = None,
                     progress: ProgressCallback = silent) -> Dict:
    """Train only the decoder on the codes generation decodes (``dequantised_noisy`` of the encoder's mu of
    flipped training blocks), keep the weights of the best validation loss on such codes, calibrate the
    existence threshold on them and write the model. The encoder, the condition, the bins and the sigma bank
    are unchanged, so the codes of every block (and a GMAE trained on them) stay valid."""
    model, codec, norm = loaded.model, loaded.codec, loaded.norm
    train_index = np.flatnonzero(arrays.split == TRAIN)
    val_index = np.flatnonzero(arrays.split == VAL)
    generator = set_determinism(seed, threads)
    rng = np.random.default_rng([seed, 1])
    trainable = [p for name, p in model.named_parameters() if name.split(".")[0] in DECODER_PARTS]
    for name, p in model.named_parameters():
        p.requires_grad_(name.split(".")[0] in DECODER_PARTS)
    optimiser = torch.optim.AdamW(trainable, lr=lr, weight_decay=1e-5)
    steps_per_epoch = int(np.ceil(len(train_index) / batch))
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=lr, total_steps=max(1, epochs * steps_per_epoch),
                                                   pct_start=0.1)
    val_mu, _ = encode_all(model, arrays, val_index, norm, codec)
    val_z = dequantised_noisy(loaded, val_mu, np.random.default_rng([seed, 2]))

    def validation_loss() -> float:
        model.train(False)
        total_loss = 0.0
        with torch.no_grad():
            for start in range(0, len(val_index), 256):
                t = to_tensors(arrays, val_index[start:start + 256], norm, codec)
                cond = model.condition(t["mask"], t["frame"])
                out = model.decode(torch.from_numpy(val_z[start:start + 256]), cond)
                total_loss += float(reconstruction_loss(model.config, out, t)) * len(t["mask"])
        return total_loss / max(len(val_index), 1)

    best, best_state, history, started = validation_loss(), None, [], time.monotonic()
    history.append({"epoch": 0, "val_reconstruction": best})
    for epoch in range(epochs):
        order = train_index[torch.randperm(len(train_index), generator=generator).numpy()]
        running = 0.0
        for step in range(steps_per_epoch):
            part = order[step * batch:(step + 1) * batch]
            t = to_tensors(arrays, part, norm, codec, rng)
            model.train(False)
            with torch.no_grad():
                cond = model.condition(t["mask"], t["frame"])
                mu, _ = model.encode(t["features"], cond)
            z = torch.from_numpy(dequantised_noisy(loaded, mu.numpy(), rng))
            model.train(True)
            loss = reconstruction_loss(model.config, model.decode(z, cond), t)
            optimiser.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(trainable, 5.0)
            optimiser.step()
            schedule.step()
            running += float(loss) * len(part)
            progress((epoch + (step + 1) / steps_per_epoch) / max(epochs, 1), f"epoch {epoch + 1}/{epochs}")
        record = {"epoch": epoch + 1, "seconds": round(time.monotonic() - started, 1),
                  "train_reconstruction": running / len(order), "val_reconstruction": validation_loss()}
        history.append(record)
        if log is not None:
            log.write(json.dumps(record) + "\n")
            log.flush()
        if record["val_reconstruction"] < best:
            best = record["val_reconstruction"]
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
    if best_state is not None:
        model.load_state_dict(best_state)
    for p in model.parameters():
        p.requires_grad_(True)
    model.train(False)
    threshold = calibrate_threshold(model, arrays, val_index if len(val_index) else train_index, norm, codec,
                                    latents=val_z if len(val_index) else None)
    meta = {**loaded.meta, "exists_threshold": threshold,
            "decoder_finetune": {"epochs": epochs, "lr": lr, "seed": seed, "threads": threads,
                                 "best_val_reconstruction": best, "history": history,
                                 "seconds": round(time.monotonic() - started, 1)}}
    save_model(output, model, codec, norm, loaded.dimq, loaded.sigma_bank, meta)
    return meta["decoder_finetune"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "resources/models/bvae.pt"))
    parser.add_argument("--dataset", default=str(ROOT / "out/train/blocks.npz"))
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--lr", type=float, default=5e-4)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--log")
    args = parser.parse_args()
    if os.path.exists(args.dataset):
        arrays = BlockArrays.load(args.dataset)
    else:
        arrays = encode_graphs([read_city_graph(str(ROOT / f"out/cities/{c}.gpkg")) for c in CITIES], seed=0)
        os.makedirs(os.path.dirname(args.dataset), exist_ok=True)
        arrays.save(args.dataset)
    loaded = load_model(args.model)
    log = open(args.log, "a", encoding="utf-8") if args.log else None
    try:
        meta = finetune_decoder(loaded, arrays, args.output, epochs=args.epochs, lr=args.lr, seed=args.seed,
                                threads=args.threads, log=log)
    finally:
        if log:
            log.close()
    print(json.dumps({k: v for k, v in meta.items() if k != "history"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
