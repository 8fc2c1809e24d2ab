"""A city's codes as training batches, and the loss on them: communities (every block within a radius of
a random target block) concatenated into one graph with their masks (``batch_of_communities``), and the
masked cross-entropy (``masked_loss``, ``batches_loss``). Training (``training.train_gmae``) and adapting
to one city (``generation.adapt``) both use them."""

from __future__ import annotations

import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
import torch

from ..common.errors import InputError
from ..graph.adjacency import community
from .bvae_data import TRAIN
from .gmae import GMAE, mask_ratio
from .gmae_model import CityCodes, graph_tensors
from .graph_layers import TableNeighbours


def batch_of_communities(cities: Sequence[CityCodes], rng: np.random.Generator, size: int, radius_m: float,
                         split: int = TRAIN, fixed_ratio: Optional[float] = None,
                         isolate: float = 0.0, mask_range: Tuple[float, float] = (0.5, 1.0)
                         ) -> Dict[str, torch.Tensor]:
    """``size`` communities around random target blocks, concatenated into one graph, with their masks.

    ``isolate``: the share of blocks that lose every edge, so that the model also learns to predict a block
    from its shape alone (the ``independent`` baseline) and leans less on any one neighbour.
    """
    weights = np.array([c.in_split(split).sum() for c in cities], dtype=float)
    if weights.sum() == 0:
        raise InputError("no block with a code in the requested split")
    qs, masked, targets, s, edges, centres_xy = [], [], [], [], [], []
    offset = 0
    for _ in range(size):
        city = cities[rng.choice(len(cities), p=weights / weights.sum())]
        candidates = np.flatnonzero(city.in_split(split))
        nodes = community(city.centroids, int(rng.choice(candidates)), radius_m)
        alone = set(np.flatnonzero(rng.random(len(nodes)) < isolate).tolist()) if isolate > 0 else set()
        local = {int(n): k for k, n in enumerate(nodes)}
        sub = [(local[int(i)] + offset, local[int(j)] + offset) for i, j in city.edges
               if int(i) in local and int(j) in local and local[int(i)] not in alone and local[int(j)] not in alone]
        target = city.in_split(split)[nodes]
        ratio = fixed_ratio if fixed_ratio is not None else mask_ratio(rng, low=mask_range[0], high=mask_range[1])
        chosen = np.flatnonzero(target)
        hidden = rng.choice(chosen, size=max(1, math.ceil(ratio * len(chosen))), replace=False)
        mask = ~city.has_code[nodes]              # blocks without a code are always masked (context only)
        mask[hidden] = True
        is_target = np.zeros(len(nodes), dtype=bool)
        is_target[hidden] = True
        qs.append(city.q[nodes])
        masked.append(mask)
        targets.append(is_target)
        s.append(city.s[nodes])
        edges.extend(sub)
        centres_xy.append(city.centroids[nodes])
        offset += len(nodes)
    return graph_tensors(np.concatenate(qs), np.concatenate(masked), np.concatenate(s), edges,
                         np.concatenate(centres_xy), np.concatenate(targets))


def masked_loss(model: GMAE, batch: Dict[str, torch.Tensor]) -> torch.Tensor:
    logits, _ = model(batch["q"], batch["masked"], batch["s"], TableNeighbours(batch["table"], batch["mask"]),
                      batch["distance"])
    t = batch["targets"]
    return torch.nn.functional.cross_entropy(logits[t].reshape(-1, model.config.levels), batch["q"][t].reshape(-1))


def batches_loss(model: GMAE, batches: Sequence[Dict]) -> float:
    """The mean masked cross-entropy of ``model`` (in evaluation mode) over ``batches``."""
    model.train(False)
    with torch.no_grad():
        return float(np.mean([float(masked_loss(model, b)) for b in batches]))
