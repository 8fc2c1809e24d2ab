"""Priority-scheduled generation (COHO Sec. 3.3): the most confident blocks first, guiding the rest.

All blocks to generate start masked; priors (blocks whose layout is given) keep their codes and are never
changed. At each of T steps the GMAE predicts every still-masked block, a code is drawn per latent dimension
from its distribution, each block's confidence is the mean log-probability of its drawn bins, and the most
confident blocks are accepted until the schedule's share is reached. As in MaskGIT, the ranking adds Gumbel
noise scaled by ``choice_noise`` x (1 - t / T) x the spread of the step's scores, so that the first blocks
are not only the most typical ones. The share after step t is, for
``cosine``, 1 - cos(pi/2 * t / T) (the paper's 1 - cos(t / T), scaled so that it is 1 at t = T: every block is
accepted at the last step); ``linear`` t / T; ``log`` log(1 + t) / log(1 + T).

Instead of its drawn bins an accepted block can take a real code (``CodePool``): of a few candidates (in
``layout``: the known blocks most similar in shape), the one its prediction finds most likely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch

from .gmae import GMAE
from .graph_layers import TableNeighbours
from .train_gmae import graph_tensors

SCHEDULES = ("cosine", "linear", "log")
#: Gumbel noise on the confidence ranking, in units of the step's score spread, annealed to 0 at t = T
#: (MaskGIT's choice temperature); 3 gave the smallest |CTS| on held-out Queens among 0, 1, 3 and 10
#: (scripts/choice_noise.py)
CHOICE_NOISE = 3.0
#: blocks whose bin probabilities are held at once: bounds the memory of a step (the logits of 50 k blocks
#: would take 2.6 GB) and keeps each pass within the CPU's caches
CHUNK = 1024


def accepted_share(t: int, steps: int, schedule: str = "cosine") -> float:
    if schedule == "cosine":
        return 1.0 - math.cos(math.pi / 2.0 * t / steps)
    if schedule == "linear":
        return t / steps
    if schedule == "log":
        return math.log1p(t) / math.log1p(steps)
    raise ValueError(f"unknown schedule {schedule!r}: one of {SCHEDULES}")


def accepted_counts(n: int, steps: int, schedule: str = "cosine") -> np.ndarray:
    """Cumulative number of blocks accepted after each step 1..T: non-decreasing, at least one new block
    per step while any is left, and all n after step T."""
    counts = np.array([int(math.floor(n * accepted_share(t, steps, schedule) + 1e-9)) for t in range(1, steps + 1)])
    counts[-1] = n
    for t in range(len(counts)):
        counts[t] = min(n, max(counts[t], (counts[t - 1] if t else 0) + 1))
    return counts


def draw_bins(probabilities: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One bin per (block, dimension) from (n, D, L) probabilities, by inverting the cumulative sum at a
    uniform draw (the same distribution as ``torch.multinomial``, several times faster here): the number of
    cumulative sums below the draw, found by binary search."""
    cumulative = probabilities.cumsum(-1)
    u = torch.rand(probabilities.shape[:-1] + (1,), generator=generator) * cumulative[..., -1:]
    return torch.searchsorted(cumulative, u).squeeze(-1).clamp(max=probabilities.shape[-1] - 1)


def tempered(logits: torch.Tensor, temperature: float) -> torch.Tensor:
    """``logits / temperature`` (no pass over the logits at temperature 1)."""
    return logits if temperature == 1.0 else logits / temperature


def draw_codes(model: GMAE, features: torch.Tensor, blocks: np.ndarray, temperature: float,
               generator: torch.Generator, chunk: int = CHUNK):
    """Codes (n, D) drawn for ``blocks`` from their context features, and each block's mean log-probability
    of its drawn bins; ``chunk`` blocks at a time."""
    codes, scores = [], []
    with torch.inference_mode():
        for start in range(0, len(blocks), chunk):
            logits = model.logits(features[torch.from_numpy(blocks[start:start + chunk])])
            probabilities = torch.softmax(tempered(logits, temperature), dim=-1)
            drawn = draw_bins(probabilities, generator)
            logp = torch.log(torch.gather(probabilities, 2, drawn.unsqueeze(-1)).squeeze(-1).clamp(min=1e-12))
            codes.append(drawn.numpy())
            scores.append(logp.mean(1).numpy())
    if not codes:
        return np.zeros((0, model.config.dims), np.int64), np.zeros(0, np.float32)
    return np.concatenate(codes), np.concatenate(scores)


@dataclass
class CodePool:
    """Real codes to choose from instead of drawn bins: ``q`` (M, D), and for each node of the graph the
    indices (n, K) into ``q`` of its candidates (e.g. the K known blocks of the most similar shape)."""

    q: np.ndarray
    candidates: np.ndarray


def pick_from_pool(model: GMAE, features: torch.Tensor, blocks: np.ndarray, pool: CodePool, temperature: float,
                   chunk: int = CHUNK):
    """For each of ``blocks``, the candidate code most likely under its predicted bin distributions, and
    its mean log-probability per dimension."""
    codes, scores = [], []
    with torch.inference_mode():
        for start in range(0, len(blocks), chunk):
            part = blocks[start:start + chunk]
            logp = torch.log_softmax(tempered(model.logits(features[torch.from_numpy(part)]), temperature), dim=-1)
            options = torch.from_numpy(pool.q[pool.candidates[part]])                # (n, K, D)
            expanded = logp.unsqueeze(1).expand(-1, options.shape[1], -1, -1)        # (n, K, D, L), a view
            score = torch.gather(expanded, 3, options.unsqueeze(-1)).squeeze(-1).mean(-1)   # (n, K)
            best = score.argmax(1)
            rows = torch.arange(len(part))
            codes.append(options[rows, best].numpy())
            scores.append(score[rows, best].numpy())
    if not codes:
        return np.zeros((0, pool.q.shape[1]), np.int64), np.zeros(0, np.float32)
    return np.concatenate(codes), np.concatenate(scores)


@dataclass
class Generated:
    q: np.ndarray            # (n, D) codes of every block (priors included)
    step: np.ndarray         # (n,) the step a block was accepted at (0 for priors, -1 never)
    confidence: np.ndarray   # (n,) mean log-probability of its drawn bins (0 for priors)


def scheduled_generation(model: GMAE, q: np.ndarray, prior: np.ndarray, generate: np.ndarray, s: np.ndarray,
                         edges, centroids: np.ndarray, steps: int = 12, schedule: str = "cosine",
                         seed: int = 0, temperature: float = 1.0, choice_noise: float = CHOICE_NOISE,
                         pool: Optional[CodePool] = None) -> Generated:
    """Generate the blocks ``generate`` (bool) given the ``prior`` (bool) codes in ``q``.

    Blocks that are neither priors nor generated (no code: unknown, cut by the extent) stay masked context.
    With a ``pool`` each accepted block takes the candidate real code most likely under its prediction
    instead of its drawn bins; the ranking still uses the drawn bins' confidence.
    """
    n = len(q)
    q = q.copy()
    prior = prior & (q[:, 0] >= 0)
    step = np.where(prior, 0, -1)
    confidence = np.zeros(n)
    todo = np.flatnonzero(generate & ~prior)
    generator = torch.Generator().manual_seed(seed)
    base = graph_tensors(q, ~prior, s, edges, centroids)
    graph = TableNeighbours(base["table"], base["mask"])
    masked = torch.from_numpy(~prior.copy())
    counts = accepted_counts(len(todo), steps, schedule) if len(todo) else np.zeros(steps, int)
    done = 0
    model.train(False)
    with torch.inference_mode():
        fixed = model.fixed_inputs(base["s"], graph, base["distance"])
        for t in range(1, steps + 1):
            left = todo[masked.numpy()[todo]]
            if len(left) == 0:
                break
            features = model.encode(torch.from_numpy(q), masked, base["s"], graph, base["distance"], fixed)
            drawn, score = draw_codes(model, features, left, temperature, generator)   # only blocks left
            take = counts[t - 1] - done
            rank = score
            if choice_noise > 0 and len(score) > 1:     # MaskGIT's annealed Gumbel noise on the ranking
                gumbel = -np.log(-np.log(torch.rand(len(score), generator=generator).numpy().clip(1e-12, 1 - 1e-12)))
                rank = score + choice_noise * (1.0 - t / steps) * score.std() * gumbel
            best = np.argsort(-rank, kind="stable")[:take]
            chosen = left[best]
            if pool is None:
                q[chosen], confidence[chosen] = drawn[best], score[best]
            else:
                q[chosen], confidence[chosen] = pick_from_pool(model, features, chosen, pool, temperature)
            step[chosen] = t
            masked[torch.from_numpy(chosen)] = False
            done += len(chosen)
    return Generated(q, step, confidence)
