"""The trainable vector-quantisation baseline of Tab. 2: one codebook of whole latent vectors.

The codebook starts at k-means centres of the training mu and is then trained through the frozen BVAE
decoder (the decoder's reconstruction loss of the chosen code, plus a commitment term pulling codes to the
mu they stand for), VQ-VAE style with the encoder and decoder fixed. Codes that no block uses are moved to
a random training mu after each epoch.
"""

from __future__ import annotations

import numpy as np
import torch

from .bvae import losses
from .bvae_data import BlockArrays
from .bvae_model import LoadedBVAE, encode_all, to_tensors


def nearest_code(mu: np.ndarray, codebook: np.ndarray) -> np.ndarray:
    d = ((mu[:, None, :] - codebook[None, :, :]) ** 2).sum(-1)
    return d.argmin(1)


def train_codebook(loaded: LoadedBVAE, arrays: BlockArrays, index: np.ndarray, size: int = 256, epochs: int = 5,
                   lr: float = 1e-2, commitment: float = 0.25, batch: int = 64, seed: int = 0) -> np.ndarray:
    """A (size, D) codebook trained on the blocks ``index``."""
    from sklearn.cluster import KMeans
    model, codec, norm = loaded.model, loaded.codec, loaded.norm
    mu, _ = encode_all(model, arrays, index, norm, codec)
    size = min(size, max(2, len(index) // 4))
    start = KMeans(n_clusters=size, n_init=3, random_state=seed).fit(mu).cluster_centers_.astype(np.float32)
    codebook = torch.nn.Parameter(torch.from_numpy(start))
    optimiser = torch.optim.Adam([codebook], lr=lr)
    for p in model.parameters():
        p.requires_grad_(False)
    rng = np.random.default_rng(seed)
    mu_t = torch.from_numpy(mu)
    try:
        for _ in range(epochs):
            order = rng.permutation(len(index))
            used = np.zeros(size, dtype=bool)
            for s in range(0, len(order), batch):
                rows = order[s:s + batch]
                t = to_tensors(arrays, index[rows], norm, codec)
                cond = model.condition(t["mask"], t["frame"])
                m = mu_t[rows]
                code = torch.cdist(m, codebook.detach()).argmin(1)
                used[code.numpy()] = True
                z = codebook[code]
                out = model.decode(z, cond)
                parts = losses(model.config, out, t, z, torch.zeros_like(z))
                loss = parts["total"] - model.config.w_kl * parts["kl"] + commitment * ((z - m) ** 2).sum(1).mean()
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
            with torch.no_grad():   # revive codes no block chose
                dead = np.flatnonzero(~used)
                if len(dead):
                    codebook[torch.from_numpy(dead)] = mu_t[torch.from_numpy(rng.integers(0, len(mu), len(dead)))]
    finally:
        for p in model.parameters():
            p.requires_grad_(True)
    return codebook.detach().numpy()
