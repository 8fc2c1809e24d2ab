"""Training the block VAE: batches, augmentation, checkpoints and resume, a loss log, the model file.

The model file is a ``torch.save`` of plain tensors, numbers and strings (loaded with ``weights_only=True``):
format tag, the model and codec configs, the weights, the feature normaliser, the DIM-Q bins and the bank of
training sigmas.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, replace
from typing import Dict, Optional, TextIO

import numpy as np
import torch

from ..common.errors import InputError
from ..common.model_file import (check_run, load_checkpoint, restore_training, run_identity, save_checkpoint,
                                 training_state)
from ..common.progress import ProgressCallback, silent
from ..common.runtime import deterministic_ops
from ..footprints.codec import CodecConfig
from ..models.bvae import BVAE, BVAEConfig, losses
from ..models.bvae_data import BlockArrays, Normaliser, TRAIN, VAL
from ..models.bvae_model import calibrate_threshold, encode_all, refined_latents, save_model, to_tensors
from ..models.dimq import DimQ
from .distributed import Ranks, combine_gradients, total


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 60
    batch: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-5
    seed: int = 0
    threads: int = 2
    augment: bool = True
    # augmentation: the share of buildings removed at random from each training block (0: none)
    drop: float = 0.0
    # a study (docs/bvae.md): each batch's mu also regressed, with this weight, onto mu refined by
    # ``refine_steps`` steps through the decoder (``refine_mu``'s steps; 0: off), so that the encoder learns
    # to give the codes refinement finds
    refine_steps: int = 0
    w_refine: float = 1.0
    levels: int = 20


def set_determinism(seed: int, threads: int) -> torch.Generator:
    torch.manual_seed(seed)
    torch.set_num_threads(max(1, threads))
    return torch.Generator().manual_seed(seed)


def evaluate_loss(model: BVAE, arrays: BlockArrays, index: np.ndarray, norm: Normaliser, codec: CodecConfig,
                  batch: int = 256) -> Dict[str, float]:
    model.train(False)
    sums: Dict[str, float] = {}
    with torch.no_grad():
        for start in range(0, len(index), batch):
            part = index[start:start + batch]
            t = to_tensors(arrays, part, norm, codec)
            out, mu, log_sigma, _ = model(t["features"], t["mask"], t["frame"], sample=False)
            for k, v in losses(model.config, out, t, mu, log_sigma).items():
                sums[k] = sums.get(k, 0.0) + float(v) * len(part)
    return {k: v / max(len(index), 1) for k, v in sums.items()}


@deterministic_ops()
def train_bvae(arrays: BlockArrays, output: str, config: BVAEConfig = BVAEConfig(),
               train: TrainConfig = TrainConfig(), codec: CodecConfig = CodecConfig(), resume: bool = False,
               progress: ProgressCallback = silent, log: Optional[TextIO] = None,
               checkpoint: Optional[str] = None, ranks: Ranks = Ranks()) -> Dict:
    """Train on the ``split == TRAIN`` blocks, keep the weights of the best validation loss, write the model.

    Under torchrun (``ranks``) each rank steps through the training blocks of its share of the cities
    (``arrays.city`` modulo the world size) in the same number of steps per epoch, and the gradients are
    combined weighted by each rank's share of the blocks; the normaliser, validation, DIM-Q and the
    existence threshold use every block, and rank 0 writes the log, the model and its own checkpoint.
    """
    if config.rows != codec.rows or config.cols != codec.cols:
        config = replace(config, rows=codec.rows, cols=codec.cols)
    train_index = np.flatnonzero(arrays.split == TRAIN)
    val_index = np.flatnonzero(arrays.split == VAL)
    if len(train_index) < train.batch:
        raise InputError(f"only {len(train_index)} training blocks: need at least one batch ({train.batch})")
    generator = set_determinism(train.seed, train.threads)
    norm = Normaliser.fit(arrays.slots[train_index], codec.rows, codec.cols, codec.columns)
    model = BVAE(config, slot_features=1 + len(norm.mean) + 1 + 6)     # the same weights on every rank
    steps_per_epoch = int(np.ceil(len(train_index) / train.batch))
    local_index = train_index[arrays.city[train_index] % ranks.world == ranks.rank]
    weight = len(local_index) / len(train_index)
    local_batch = max(1, int(np.ceil(len(local_index) / steps_per_epoch))) if ranks.distributed else train.batch
    if ranks.distributed:
        generator = torch.Generator().manual_seed(train.seed * 1000 + ranks.rank)
        torch.manual_seed(train.seed * 1000 + ranks.rank)                # each rank's own sampling noise
    optimiser = torch.optim.AdamW(model.parameters(), lr=train.lr, weight_decay=train.weight_decay)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=train.lr,
                                                   total_steps=train.epochs * steps_per_epoch)
    checkpoint = (checkpoint or output + ".ckpt") + (f".rank{ranks.rank}" if ranks.distributed else "")
    start_epoch, best, best_state, history = 0, float("inf"), None, []
    run = run_identity(cities=list(arrays.cities), blocks=len(arrays.split), config=asdict(config),
                       codec=asdict(codec), train={k: v for k, v in asdict(train).items() if k != "threads"},
                       world=ranks.world)
    if resume and os.path.exists(checkpoint):
        state = load_checkpoint(checkpoint)
        check_run(state, run, checkpoint)
        restore_training(state, model, optimiser, schedule, checkpoint)
        generator.set_state(state["generator"])
        start_epoch, best, best_state = int(state["epoch"]), float(json.loads(state["best"])), state["best_state"]
        history = json.loads(state["history"])
    rng = np.random.default_rng([train.seed, 0] + ([ranks.rank] if ranks.distributed else []))  # augmentation
    if resume and os.path.exists(checkpoint):
        rng.bit_generator.state = json.loads(state["augment_rng"])
    started = time.monotonic()
    for epoch in range(start_epoch, train.epochs):
        model.train()
        order = local_index[torch.randperm(len(local_index), generator=generator).numpy()]
        totals: Dict[str, float] = {}
        for step in range(steps_per_epoch):
            part = order[step * local_batch:(step + 1) * local_batch]
            if len(part) == 0:                   # a rank whose share ran out still joins the step
                part = order[:1]
            t = to_tensors(arrays, part, norm, codec, rng if train.augment else None, train.drop)
            out, mu, log_sigma, cond = model(t["features"], t["mask"], t["frame"])
            parts = losses(config, out, t, mu, log_sigma)
            if train.refine_steps > 0:
                target = refined_latents(model, t, mu.detach(), cond.detach(), train.refine_steps)
                parts["refine"] = ((mu - target) ** 2).sum(1).mean()
                parts["total"] = parts["total"] + train.w_refine * parts["refine"]
            optimiser.zero_grad()
            parts["total"].backward()
            combine_gradients(model, weight, ranks)
            torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
            optimiser.step()
            schedule.step()
            for k, v in parts.items():
                totals[k] = totals.get(k, 0.0) + float(v) * len(part)
            progress((epoch + (step + 1) / steps_per_epoch) / train.epochs,
                     f"epoch {epoch + 1}/{train.epochs} loss {float(parts['total']):.3f}")
        record = {"epoch": epoch + 1, "seconds": round(time.monotonic() - started, 1),
                  **{f"train_{k}": total(v / len(order) * weight, ranks) for k, v in totals.items()},
                  **{f"val_{k}": v for k, v in evaluate_loss(model, arrays, val_index, norm, codec).items()}}
        history.append(record)
        if log is not None and ranks.main:
            log.write(json.dumps(record) + "\n")
            log.flush()
        if record.get("val_total", record["train_total"]) < best:
            best = record.get("val_total", record["train_total"])
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        save_checkpoint(checkpoint, {**training_state(model, optimiser, schedule), "run": run,
                                     "generator": generator.get_state(),
                                     "epoch": epoch + 1, "best": json.dumps(best), "best_state": best_state,
                                     "history": json.dumps(history),
                                     "augment_rng": json.dumps(rng.bit_generator.state)})
    if best_state is not None:
        model.load_state_dict(best_state)
    mu, sigma = encode_all(model, arrays, train_index, norm, codec)
    threshold = calibrate_threshold(model, arrays, val_index if len(val_index) else train_index, norm, codec)
    meta = {"cities": arrays.cities, "exists_threshold": threshold, "seconds": round(time.monotonic() - started, 1), "train_blocks": int(len(train_index)), "val_blocks": int(len(val_index)),
            "train": asdict(train), "history": history, "best_val_total": best, "processes": ranks.world}
    if ranks.main:
        save_model(output, model, codec, norm, DimQ.fit(mu, train.levels), sigma, meta)
    return meta
