"""Dimensional quantisation (DIM-Q, COHO Sec. 3.1): each latent dimension cut into L equal-percentile bins.

q_i[d] is the bin of mu_i[d] among the training mu of dimension d; a bin decodes to its representative, the
training quantile at the bin's middle percentile. sigma is not predicted: it is drawn from the bank of
training sigmas (one whole training block's sigma vector at a time), as the supplement describes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class DimQ:
    edges: np.ndarray     # (D, L - 1) inner bin edges per dimension
    centres: np.ndarray   # (D, L) representative value per bin

    @property
    def levels(self) -> int:
        return self.centres.shape[1]

    @classmethod
    def fit(cls, mu: np.ndarray, levels: int = 20) -> "DimQ":
        if levels < 2:
            raise ValueError("DIM-Q needs at least 2 levels")
        edges = np.quantile(mu, np.arange(1, levels) / levels, axis=0).T
        centres = np.quantile(mu, (np.arange(levels) + 0.5) / levels, axis=0).T
        return cls(edges.astype(np.float32), centres.astype(np.float32))

    def quantise(self, mu: np.ndarray) -> np.ndarray:
        """(n, D) integer codes in [0, L)."""
        return np.stack([np.searchsorted(self.edges[d], mu[:, d], side="right") for d in range(mu.shape[1])], 1)

    def dequantise(self, q: np.ndarray) -> np.ndarray:
        return self.centres[np.arange(q.shape[1])[None, :], q]


def sample_sigma(bank: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n sigma vectors drawn (with replacement) from the training bank."""
    return bank[rng.integers(0, len(bank), size=n)]


def sigma_noise(bank: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """What decoding adds to n de-quantised codes (n, D): a training sigma each (``sample_sigma``) times
    standard normal noise."""
    sigma = sample_sigma(bank, n, rng)
    return sigma * rng.standard_normal(sigma.shape)
