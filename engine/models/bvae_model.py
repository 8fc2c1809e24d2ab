"""The block VAE as a model file and as it runs: saved, loaded (``LoadedBVAE``), blocks encoded to mu and
sigma (``encode_all``), mu refined through the frozen decoder (``refine_mu``). Training (``train_bvae``)
and generation both use it; it imports nothing from training.

The model file is a ``torch.save`` of plain tensors, numbers and strings (loaded with ``weights_only=True``):
format tag, the model and codec configs, the weights, the feature normaliser, the DIM-Q bins and the bank of
training sigmas.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Dict, Optional

import numpy as np
import torch

from ..common.errors import InputError
from ..common.model_file import (build_model, config_from, content_sha256, json_text, load_payload, load_state,
                                 require, save_payload)
from ..common.progress import ProgressCallback
from ..common.runtime import torch_threads
from ..footprints.codec import CodecConfig, LIMITS as CODEC_LIMITS
from .bvae import BVAE, BVAEConfig, reconstruction_loss
from .bvae_data import (BlockArrays, CONTINUOUS_INDEX, Normaliser, drop_buildings, flip, model_inputs,
                        slots_from_outputs)
from .dimq import DimQ

MODEL_FORMAT = "coho-bvae/3"   # 2: packed positions relative to even spacing; 3: slot-wise latent readout
#: ``refine_mu``: Adam steps through the frozen decoder and their size (docs/bvae.md, "Design choices and why")
REFINE_STEPS = 30
REFINE_LR = 0.02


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


#: blocks decoded at once: a block's decoded grid can differ in its last bits with the other blocks of its
#: batch (the matrix kernels), so whoever splits the decoding keeps these batches whole
DECODE_BATCH = 64

def decode_latents(loaded: LoadedBVAE, arrays: BlockArrays, index: np.ndarray, z: np.ndarray,
                   batch: int = DECODE_BATCH) -> np.ndarray:
    """Raw slot grids (n, S, 9) decoded from latents z for the blocks ``index``.

    The slot grid's graph layers are many small element-wise operations: on one thread, in batches that
    stay in the CPU's caches, they run faster than spread over two cores (2,048 blocks: 2.07 s against
    2.87 s for two threads and batches of 256, a one-off timing on this project's machine).
    """
    model, out_slots = loaded.model, []
    with torch.inference_mode(), torch_threads(1):
        for start in range(0, len(index), batch):
            part = index[start:start + batch]
            cond = model.condition(torch.from_numpy(arrays.mask[part]), torch.from_numpy(arrays.frame[part]))
            out = model.decode(torch.from_numpy(z[start:start + batch].astype(np.float32)), cond)
            share = out["log_share"].numpy() if "log_share" in out else None
            out_slots.append(slots_from_outputs(model.existence(out).numpy(), out["continuous"].numpy(),
                                                out["shape"].numpy(), out["height"].numpy(), loaded.norm,
                                                loaded.exists_threshold, share))
    return np.concatenate(out_slots) if out_slots else np.zeros((0,) + arrays.slots.shape[1:], np.float32)
