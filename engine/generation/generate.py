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
from typing import Callable, Optional, Tuple

import numpy as np
import torch

from ..common.progress import ProgressCallback
from ..models.gmae import GMAE
from ..models.gmae_model import graph_tensors
from ..models.graph_layers import TableNeighbours
from .options import CHOICE_NOISE, SCHEDULES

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


def draw_bins(cumulative: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One bin per (block, dimension) from ``cumulative`` (n, L, D) probabilities summed over the bins in
    order (unnormalised: the last row is the total), by inverting the cumulative sum at a uniform draw:
    the number of cumulative sums below the draw (the same distribution as ``torch.multinomial``)."""
    u = torch.rand((cumulative.shape[0], 1, cumulative.shape[2]), generator=generator) * cumulative[:, -1:]
    return (cumulative[:, :-1] < u).sum(1, dtype=torch.int32).long()


def bin_distributions(logits: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
    """From level-major logits (n, L, D): the cumulative sums over the bins of exp(logit - its dimension's
    largest), and the log normaliser (n, D), so that a bin's log-probability is its logit less it."""
    top = logits.amax(1, keepdim=True)
    cumulative = (logits - top).exp_()
    for level in range(1, cumulative.shape[1]):        # in place: faster here than cumsum over axis 1
        cumulative[:, level] += cumulative[:, level - 1]
    return cumulative, top[:, 0] + cumulative[:, -1].log()


def mean_log_probabilities(logits: torch.Tensor, log_normaliser: torch.Tensor,
                           codes: torch.Tensor) -> torch.Tensor:
    """The mean log-probability over the dimensions of each of K ``codes`` (n, K, D) per block: (n, K)."""
    n, levels, dims = logits.shape
    index = (codes * dims + torch.arange(dims)).view(n, -1)                     # into the flat (L, D) rows
    picked = torch.gather(logits.reshape(n, levels * dims), 1, index).view(codes.shape)
    return (picked - log_normaliser.unsqueeze(1)).mean(-1)


def tempered(logits: torch.Tensor, temperature: float) -> torch.Tensor:
    """``logits / temperature`` (no pass over the logits at temperature 1)."""
    return logits if temperature == 1.0 else logits / temperature


@dataclass
class CodePool:
    """Real codes to choose from instead of drawn bins: ``q`` (M, D), and for each node of the graph the
    indices (n, K) into ``q`` of its candidates (e.g. the K known blocks of the most similar shape)."""

    q: np.ndarray
    candidates: np.ndarray


@dataclass
class Prediction:
    """One step's prediction for some blocks: ``score`` (n,) the mean log-probability of the bins drawn
    for each, ``codes`` (n, D) those bins (without a pool); with a pool, ``pick`` (n,) which of a block's
    candidates its prediction finds most likely and ``pick_score`` that candidate's mean log-probability."""

    score: np.ndarray
    codes: Optional[np.ndarray] = None
    pick: Optional[np.ndarray] = None
    pick_score: Optional[np.ndarray] = None


def predict(model: GMAE, features: torch.Tensor, blocks: np.ndarray, temperature: float,
            generator: Optional[torch.Generator], pool: Optional[CodePool] = None,
            chunk: int = CHUNK, after_chunk: Optional[Callable[[float], None]] = None) -> Prediction:
    """Draw a code for each of ``blocks`` from its context features and score it; with a ``pool`` also pick
    its most likely candidate, from the same logits. ``chunk`` blocks at a time. With a pool and no
    ``generator`` nothing is drawn (``score`` is then empty). ``after_chunk``, if given, is called with the
    share of ``blocks`` done after each chunk (a progress callback may stop the work there)."""
    if pool is None and generator is None:
        raise ValueError("predict needs a generator to draw codes without a pool")
    codes, scores, picks, pick_scores = [], [], [], []
    with torch.inference_mode():
        for start in range(0, len(blocks), chunk):
            part = blocks[start:start + chunk]
            logits = tempered(model.logits_by_level(features[torch.from_numpy(part)]), temperature)
            cumulative, log_normaliser = bin_distributions(logits)
            if generator is not None:
                drawn = draw_bins(cumulative, generator)
                scores.append((logits.gather(1, drawn.unsqueeze(1))[:, 0] - log_normaliser).mean(1).numpy())
            if pool is None:
                codes.append(drawn.numpy())
                if after_chunk is not None:
                    after_chunk(min(start + chunk, len(blocks)) / len(blocks))
                continue
            options = torch.from_numpy(pool.q[pool.candidates[part]])                 # (n, K, D)
            score = mean_log_probabilities(logits, log_normaliser, options)
            best = score.argmax(1)
            picks.append(best.numpy())
            pick_scores.append(score[torch.arange(len(part)), best].numpy())
            if after_chunk is not None:
                after_chunk(min(start + chunk, len(blocks)) / len(blocks))
    if pool is None:
        return Prediction(joined(scores, np.zeros(0, np.float32)),
                          codes=joined(codes, np.zeros((0, model.config.dims), np.int64)))
    return Prediction(joined(scores, np.zeros(0, np.float32)), pick=joined(picks, np.zeros(0, np.int64)),
                      pick_score=joined(pick_scores, np.zeros(0, np.float32)))


def joined(parts: list, empty: np.ndarray) -> np.ndarray:
    """The chunks' arrays one after the other, or ``empty`` when there were none."""
    return np.concatenate(parts) if parts else empty


def pick_from_pool(model: GMAE, features: torch.Tensor, blocks: np.ndarray, pool: CodePool,
                   temperature: float = 1.0) -> Tuple[np.ndarray, np.ndarray]:
    """For each of ``blocks``, the candidate code most likely under its predicted bin distributions, and
    its mean log-probability per dimension (``predict``'s pick, without drawing)."""
    prediction = predict(model, features, blocks, temperature, None, pool)
    return pool.q[pool.candidates[blocks, prediction.pick]], prediction.pick_score


@dataclass
class Generated:
    q: np.ndarray            # (n, D) codes of every block (priors included)
    step: np.ndarray         # (n,) the step a block was accepted at (0 for priors, -1 never)
    confidence: np.ndarray   # (n,) mean log-probability of its drawn bins or its pool code (0 for priors)


def scheduled_generation(model: GMAE, q: np.ndarray, prior: np.ndarray, generate: np.ndarray, s: np.ndarray,
                         edges, centroids: np.ndarray, steps: int = 12, schedule: str = "cosine",
                         seed: int = 0, temperature: float = 1.0, choice_noise: float = CHOICE_NOISE,
                         pool: Optional[CodePool] = None, progress: Optional[ProgressCallback] = None) -> Generated:
    """Generate the blocks ``generate`` (bool) given the ``prior`` (bool) codes in ``q``.

    Blocks that are neither priors nor generated (no code: unknown, cut by the extent) stay masked context.
    With a ``pool`` each accepted block takes the candidate real code most likely under its prediction
    instead of its drawn bins; the ranking still uses the drawn bins' confidence.
    ``progress``, if given, is called before each step's graph pass and after each chunk of its predictions
    (a callback that raises, e.g. ``progress.Cancelled``, stops generation there); it draws nothing, so
    the result is the same with and without it.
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
            step_done = None
            if progress is not None:
                progress((t - 1) / steps, f"generation step {t} of {steps}")
                step_done = lambda share, t=t: progress((t - 1 + share) / steps, f"generation step {t} of {steps}")
            features = model.encode(torch.from_numpy(q), masked, base["s"], graph, base["distance"], fixed)
            prediction = predict(model, features, left, temperature, generator, pool,   # only blocks left
                                 after_chunk=step_done)
            take = counts[t - 1] - done
            score = prediction.score
            rank = score
            if choice_noise > 0 and len(score) > 1:     # MaskGIT's annealed Gumbel noise on the ranking
                gumbel = -np.log(-np.log(torch.rand(len(score), generator=generator).numpy().clip(1e-12, 1 - 1e-12)))
                rank = score + choice_noise * (1.0 - t / steps) * score.std() * gumbel
            best = np.argsort(-rank, kind="stable")[:take]
            chosen = left[best]
            if pool is None:
                q[chosen], confidence[chosen] = prediction.codes[best], score[best]
            else:
                q[chosen] = pool.q[pool.candidates[chosen, prediction.pick[best]]]
                confidence[chosen] = prediction.pick_score[best]
            step[chosen] = t
            masked[torch.from_numpy(chosen)] = False
            done += len(chosen)
    if progress is not None:
        progress(1.0, "generated")
    return Generated(q, step, confidence)
