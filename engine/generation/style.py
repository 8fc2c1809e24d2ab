"""Semantic manipulation by super nodes (COHO supplement Sec. 4): steer generation towards a style source.

Every block to generate gets ``strength`` super nodes of its own: copies of randomly drawn source blocks
(their codes q and shape features s), each joined to it by one edge of ``SUPER_DISTANCE_M``. Super nodes
are priors: the GMAE reads them as known neighbours, the schedule never changes them, and they are dropped
before anything is decoded or written.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..common.errors import InputError
from ..models.gmae_model import CityCodes

SUPER_DISTANCE_M = 100.0


@dataclass
class StyleSource:
    q: np.ndarray   # (k, D) codes of the source blocks
    s: np.ndarray   # (k, 4) their shape inputs

    @classmethod
    def from_codes(cls, codes: CityCodes, blocks: Optional[Sequence[int]] = None,
                   occupied: Optional[np.ndarray] = None) -> "StyleSource":
        """The coded (by default: occupied) blocks of a city, or the listed block ids."""
        chosen = np.flatnonzero(codes.has_code & (occupied if occupied is not None else True))
        if blocks is not None:
            wanted = np.asarray(list(blocks), dtype=int)
            missing = sorted(set(wanted.tolist()) - set(chosen.tolist()))
            if missing:
                raise InputError(f"style blocks without a layout code: {missing[:10]}")
            chosen = wanted
        if len(chosen) == 0:
            raise InputError("the style source has no block with buildings to copy a style from")
        return cls(codes.q[chosen], codes.s[chosen])


def with_super_nodes(q: np.ndarray, prior: np.ndarray, generate: np.ndarray, s: np.ndarray, edges: List[Tuple],
                     centroids: np.ndarray, source: StyleSource, strength: int, rng: np.random.Generator):
    """The graph extended by super nodes; returns (q, prior, generate, s, edges, centroids) of n + added nodes."""
    if strength < 0:
        raise InputError("--style-strength must be 0 or more")
    targets = np.flatnonzero(generate)
    if strength == 0 or len(targets) == 0:
        return q, prior, generate, s, edges, centroids
    n, added = len(q), len(targets) * strength
    pick = rng.integers(0, len(source.q), size=added)
    owner = np.repeat(targets, strength)
    new_edges = [(int(b), n + k) for k, b in enumerate(owner)]
    return (np.concatenate([q, source.q[pick]]), np.concatenate([prior, np.ones(added, bool)]),
            np.concatenate([generate, np.zeros(added, bool)]), np.concatenate([s, source.s[pick]]),
            list(edges) + new_edges, np.concatenate([centroids, centroids[owner] + [SUPER_DISTANCE_M, 0.0]]))
