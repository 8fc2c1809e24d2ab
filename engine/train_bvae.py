"""Training the block VAE: batches, augmentation, checkpoints and resume, a loss log, the model file.

The model file is a ``torch.save`` of plain tensors, numbers and strings (loaded with ``weights_only=True``):
format tag, the model and codec configs, the weights, the feature normaliser, the DIM-Q bins and the bank of
training sigmas.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Dict, Optional, TextIO

import numpy as np
import torch

from .bvae import BVAE, BVAEConfig, losses, reconstruction_loss
from .bvae_data import (CONTINUOUS_INDEX, TRAIN, VAL, BlockArrays, Normaliser, drop_buildings, flip,
                        model_inputs)
from .codec import LIMITS as CODEC_LIMITS, CodecConfig
from .dimq import DimQ
from .errors import InputError
from .runtime import deterministic_ops
from .distributed import Ranks, combine_gradients, total
from .model_file import (build_model, config_from, content_sha256, json_text, load_checkpoint, load_payload,
                         load_state, require, restore_training, run_identity, check_run, save_checkpoint,
                         save_payload, training_state)
from .progress import ProgressCallback, silent

MODEL_FORMAT = "coho-bvae/3"   # 2: packed positions relative to even spacing; 3: slot-wise latent readout
#: ``refine_mu``: Adam steps through the frozen decoder and their size (docs/bvae.md, "The encoder's gap")
REFINE_STEPS = 30
REFINE_LR = 0.02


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


def to_tensors(arrays: BlockArrays, index: np.ndarray, norm: Normaliser, codec: CodecConfig,
               rng: Optional[np.random.Generator] = None, drop: float = 0.0) -> Dict[str, torch.Tensor]:
    """Model inputs and targets of the blocks ``index``; with ``rng`` augmented (flips, and buildings
    removed at random with probability ``drop``)."""
    slots, mask, frame = arrays.slots[index], arrays.mask[index], arrays.frame[index]
    if rng is not None:
        along, across = rng.random() < 0.5, rng.random() < 0.5
        if along or across:
            slots, mask, frame = flip(slots, mask, frame, codec.rows, codec.cols, along, across, codec.columns)
        if drop > 0:
            slots = drop_buildings(slots, codec.rows, codec.cols, drop, rng, codec.columns)
    inputs = model_inputs(slots, norm)
    out = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in inputs.items()}
    out["mask"], out["frame"] = torch.from_numpy(np.ascontiguousarray(mask)), torch.from_numpy(frame)
    return out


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


def encode_all(model: BVAE, arrays: BlockArrays, index: np.ndarray, norm: Normaliser, codec: CodecConfig,
               batch: int = 256, progress: Optional[ProgressCallback] = None):
    """mu and sigma of the given blocks, (n, D) each. ``progress``, if given, is called after each batch (a
    callback that raises stops the work there); the batches, and so the bits, are the same without it."""
    if len(index) == 0:
        return np.zeros((0, model.config.latent), np.float32), np.zeros((0, model.config.latent), np.float32)
    model.train(False)
    mus, sigmas = [], []
    with torch.no_grad():
        for start in range(0, len(index), batch):
            t = to_tensors(arrays, index[start:start + batch], norm, codec)
            cond = model.condition(t["mask"], t["frame"])
            mu, log_sigma = model.encode(t["features"], cond)
            mus.append(mu.numpy())
            sigmas.append(log_sigma.exp().numpy())
            if progress is not None:
                progress(min(start + batch, len(index)) / len(index), "encoding blocks")
    return np.concatenate(mus), np.concatenate(sigmas)


def refined_latents(model: BVAE, target: Dict[str, torch.Tensor], z: torch.Tensor, cond: torch.Tensor,
                    steps: int, lr: float = REFINE_LR) -> torch.Tensor:
    """``z`` after ``steps`` Adam steps on ``reconstruction_loss`` of ``target`` through the decoder; only
    z's gradient is taken (none reaches the weights)."""
    z = z.detach().clone().requires_grad_(True)
    optimiser = torch.optim.Adam([z], lr=lr)
    for _ in range(steps):
        loss = reconstruction_loss(model.config, model.decode(z, cond), target)
        z.grad, = torch.autograd.grad(loss, [z])
        optimiser.step()
    return z.detach()


def refine_mu(model: BVAE, arrays: BlockArrays, index: np.ndarray, mu: np.ndarray, norm: Normaliser,
              codec: CodecConfig, steps: int = REFINE_STEPS, lr: float = REFINE_LR, batch: int = 256) -> np.ndarray:
    """``mu`` (float32) of the blocks ``index`` moved by ``steps`` Adam steps on the reconstruction loss
    through the frozen decoder (``reconstruction_loss``: mu decoded as it is, no noise), ``batch`` blocks at
    a time: semi-amortised inference (Kim et al., 2018). The encoder leaves an amortisation gap on training
    and held-out blocks alike, which a few steps close in part (docs/bvae.md). The blocks of a batch share
    the loss's normalisation, so a block's result depends a little on its batch. The model comes back as it
    was (weights, trainable flags, mode)."""
    mu = np.array(mu, dtype=np.float32)
    if steps <= 0 or len(index) == 0:
        return mu
    was_training = model.training
    model.train(False)
    trainable = [p.requires_grad for p in model.parameters()]
    for p in model.parameters():
        p.requires_grad_(False)
    refined = []
    try:
        with torch.inference_mode(False), torch.enable_grad():
            for start in range(0, len(index), batch):
                t = to_tensors(arrays, index[start:start + batch], norm, codec)
                with torch.no_grad():
                    cond = model.condition(t["mask"], t["frame"])
                refined.append(refined_latents(model, t, torch.from_numpy(mu[start:start + batch].copy()), cond,
                                               steps, lr).numpy())
    finally:
        for p, flag in zip(model.parameters(), trainable):
            p.requires_grad_(flag)
        model.train(was_training)
    return np.concatenate(refined)


def save_model(path: str, model: BVAE, codec: CodecConfig, norm: Normaliser, dimq: DimQ, sigma_bank: np.ndarray,
               meta: Dict) -> None:
    # torch 1.13's weights_only loader reads tensors, strings and ints but not Python floats: every
    # non-tensor value travels as JSON text
    payload = {
        "format": MODEL_FORMAT, "config": json.dumps(model.config.as_dict()), "codec": json.dumps(asdict(codec)),
        "state": model.state_dict(), "norm_mean": torch.from_numpy(norm.mean), "norm_std": torch.from_numpy(norm.std),
        "dimq_edges": torch.from_numpy(dimq.edges), "dimq_centres": torch.from_numpy(dimq.centres),
        "sigma_bank": torch.from_numpy(sigma_bank.astype(np.float32)), "meta": json.dumps(meta),
    }
    save_payload(path, payload)


@dataclass
class LoadedBVAE:
    model: BVAE
    codec: CodecConfig
    norm: Normaliser
    dimq: DimQ
    sigma_bank: np.ndarray
    meta: Dict
    _sha256: Optional[str] = field(default=None, repr=False, compare=False)

    @property
    def exists_threshold(self) -> float:
        return float(self.meta.get("exists_threshold", 0.5))

    def sha256(self) -> str:
        """The block VAE's identity: the sha256 of its configs, weights, normaliser, DIM-Q bins and sigma
        bank (``model_file.content_sha256``; not of its training record), the same for the model in memory
        and read back from its file. A GMAE file records the one of the block VAE that made its codes."""
        if self._sha256 is None:
            items = {f"state.{k}": v for k, v in self.model.state_dict().items()}
            items.update({"config": self.model.config.as_dict(), "codec": asdict(self.codec),
                          "norm_mean": np.asarray(self.norm.mean, np.float64),
                          "norm_std": np.asarray(self.norm.std, np.float64),
                          "dimq_edges": np.asarray(self.dimq.edges, np.float64),
                          "dimq_centres": np.asarray(self.dimq.centres, np.float64),
                          "sigma_bank": np.asarray(self.sigma_bank, np.float32).astype(np.float64)})
            self._sha256 = content_sha256(items)
        return self._sha256


def calibrate_threshold(model: BVAE, arrays: BlockArrays, index: np.ndarray, norm: Normaliser,
                        codec: CodecConfig, latents: Optional[np.ndarray] = None) -> float:
    """The existence probability threshold that best reproduces the blocks' building counts.

    Decoding mu of the given (validation) blocks (or ``latents``, one row per block), it picks the threshold
    in 0.05 .. 0.95 with the least sum over blocks of |decoded count - real count|.
    """
    if len(index) == 0:
        return 0.5
    mu = encode_all(model, arrays, index, norm, codec)[0] if latents is None else latents.astype(np.float32)
    probabilities = []
    with torch.no_grad():
        for start in range(0, len(index), 256):
            part = index[start:start + 256]
            cond = model.condition(torch.from_numpy(arrays.mask[part]), torch.from_numpy(arrays.frame[part]))
            out = model.decode(torch.from_numpy(mu[start:start + 256]), cond)
            probabilities.append(torch.sigmoid(model.existence(out)).numpy())
    p = np.concatenate(probabilities)
    real = (arrays.slots[index, :, 0] > 0.5).sum(1)
    grid = np.round(np.arange(0.05, 0.951, 0.025), 3)
    errors = [np.abs((p >= t).sum(1) - real).sum() for t in grid]
    return float(grid[int(np.argmin(errors))])


def load_model(path: str) -> LoadedBVAE:
    """Load a BVAE model file; a clear error for a missing, corrupt, foreign or broken file (a missing part,
    a config that is not JSON or has an unknown key, weights that do not fit or are not finite)."""
    what = "block VAE"
    payload = load_payload(path, MODEL_FORMAT, what)
    require(payload, {"config": str, "codec": str, "state": dict, "norm_mean": torch.Tensor,
                      "norm_std": torch.Tensor, "dimq_edges": torch.Tensor, "dimq_centres": torch.Tensor,
                      "sigma_bank": torch.Tensor, "meta": str}, path, what)
    config = config_from(BVAEConfig, payload, "config", path, what)
    codec = config_from(CodecConfig, payload, "codec", path, what)
    for key, (low, high) in CODEC_LIMITS.items():
        if not low <= getattr(codec, key) <= high:
            raise InputError(f"{path}: the {what}'s codec has {key} = {getattr(codec, key)}, outside {low} to {high}: "
                             "not a model this engine made")
    meta = json_text(payload, "meta", path, what)
    mean, std = payload["norm_mean"].double().numpy(), payload["norm_std"].double().numpy()
    edges, centres = payload["dimq_edges"].numpy(), payload["dimq_centres"].numpy()
    bank = payload["sigma_bank"].numpy()
    latent = centres.shape[0] if centres.ndim == 2 else -1
    if mean.shape != (len(CONTINUOUS_INDEX) + 1,) or std.shape != mean.shape or not (std > 0).all():
        raise InputError(f"{path}: a broken {what} model file: its normaliser has shapes {tuple(mean.shape)} and "
                         f"{tuple(std.shape)} or a spread that is not positive")
    if centres.ndim != 2 or centres.shape[1] < 2 or edges.shape != (latent, centres.shape[1] - 1) or \
            latent != config.latent or bank.ndim != 2 or bank.shape[1] != latent or len(bank) == 0:
        raise InputError(f"{path}: a broken {what} model file: its DIM-Q bins {tuple(edges.shape)}, "
                         f"{tuple(centres.shape)} and sigma bank {tuple(bank.shape)} do not fit its latent "
                         f"({config.latent} dimensions)")
    norm = Normaliser(payload["norm_mean"].numpy(), payload["norm_std"].numpy(), codec.rows, codec.cols,
                      codec.columns)
    model = build_model(lambda: BVAE(config, slot_features=1 + len(norm.mean) + 1 + 6), path, what)
    load_state(model, payload["state"], path)
    threshold = meta.get("exists_threshold", 0.5)
    if not isinstance(threshold, (int, float)) or not 0.0 <= threshold <= 1.0:
        raise InputError(f"{path}: a broken {what} model file: its exists_threshold is {threshold!r}")
    return LoadedBVAE(model, codec, norm, DimQ(edges, centres), bank, meta)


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
