"""Stage 6: edges between adjacent blocks, with centroid distance d_ij, and community sampling.

Definition. Two blocks are adjacent when they face each other across one road segment:

* **road**: their boundaries share at least ``min_shared_m`` (1 m) of road centreline. Blocks that meet
  only at a junction corner share a point, not a segment, and are not adjacent.
* **bridged**: a dual carriageway leaves a thin median face (dropped as ``sliver`` or ``small``) between
  the blocks on its two sides. Two blocks that both border the same dropped median face are adjacent
  when the part of one's boundary within ``bridge_m`` (20 m) of the other is longer than
  ``2 * bridge_m + min_shared_m``: they face each other across the median, not only at a corner (a corner
  contact leaves at most ``2 * bridge_m`` of boundary within that distance).

Shared boundary is found exactly from the polygonised faces, which share their noded vertices.
Blocks given as polygons (``--blocks``) are adjacent where they share boundary segments (coverage
topology, as census blocks have). The graph may have several components and isolated blocks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np
from shapely.geometry import Polygon

from ..common.geometry import exterior_xy


@dataclass(frozen=True)
class AdjacencyOptions:
    min_shared_m: float = 1.0
    bridge_m: float = 20.0


def _rings(polygon: Polygon) -> List[np.ndarray]:
    rings = [exterior_xy(polygon)]
    rings.extend(np.asarray(r.coords)[:-1, :2] for r in polygon.interiors)
    return rings


def shared_boundary(faces: Sequence[Polygon]) -> Dict[Tuple[int, int], float]:
    """Length of boundary shared by each pair of faces (i < j) that share a segment."""
    starts, ends, owners = [], [], []
    for index, face in enumerate(faces):
        for ring in _rings(face):
            if len(ring) < 2:
                continue
            starts.append(ring)
            ends.append(np.roll(ring, -1, axis=0))
            owners.append(np.full(len(ring), index))
    if not starts:
        return {}
    a, b, owner = np.concatenate(starts), np.concatenate(ends), np.concatenate(owners)
    qa, qb = np.round(a * 1000).astype(np.int64), np.round(b * 1000).astype(np.int64)
    swap = (qa[:, 0] > qb[:, 0]) | ((qa[:, 0] == qb[:, 0]) & (qa[:, 1] > qb[:, 1]))
    lo, hi = np.where(swap[:, None], qb, qa), np.where(swap[:, None], qa, qb)
    keys = np.column_stack([lo, hi])
    order = np.lexsort(keys.T[::-1])
    keys, owner, length = keys[order], owner[order], np.hypot(*(b - a)[order].T)
    same = np.all(keys[1:] == keys[:-1], axis=1) & (owner[1:] != owner[:-1])
    first, second = owner[:-1][same], owner[1:][same]
    pair_lo, pair_hi = np.minimum(first, second), np.maximum(first, second)
    shared: Dict[Tuple[int, int], float] = {}
    for i, j, l in zip(pair_lo.tolist(), pair_hi.tolist(), length[:-1][same].tolist()):
        shared[(i, j)] = shared.get((i, j), 0.0) + l
    return shared


def faces_across(a: Polygon, b: Polygon, options: AdjacencyOptions) -> bool:
    """True when ``a`` and ``b`` face each other along more than a corner within ``bridge_m``."""
    if a.distance(b) > options.bridge_m:
        return False
    facing = a.boundary.intersection(b.buffer(options.bridge_m, resolution=4)).length
    return facing > 2.0 * options.bridge_m + options.min_shared_m


def block_edges(faces: Sequence[Polygon], is_block: np.ndarray, bridgeable: np.ndarray,
                options: AdjacencyOptions = AdjacencyOptions()) -> Tuple[np.ndarray, np.ndarray]:
    """Edges between block faces as (m, 2) face indices (i < j) and their kind (road / bridged)."""
    shared = shared_boundary(faces)
    edges = {(i, j): "road" for (i, j), l in shared.items()
             if l >= options.min_shared_m and is_block[i] and is_block[j]}
    neighbours: Dict[int, List[int]] = {}
    for (i, j), l in shared.items():
        if l < options.min_shared_m:
            continue
        if bridgeable[i] and is_block[j]:
            neighbours.setdefault(i, []).append(j)
        elif bridgeable[j] and is_block[i]:
            neighbours.setdefault(j, []).append(i)
    for around in neighbours.values():
        for x in range(len(around)):
            for y in range(x + 1, len(around)):
                i, j = min(around[x], around[y]), max(around[x], around[y])
                if (i, j) not in edges and faces_across(faces[i], faces[j], options):
                    edges[(i, j)] = "bridged"
    pairs = sorted(edges)
    return np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array([edges[p] for p in pairs], dtype=str)


def community(centroids: np.ndarray, centre: int, radius_m: float = 500.0) -> np.ndarray:
    """Indices of the blocks whose centroid lies within ``radius_m`` of block ``centre``'s centroid."""
    d = np.hypot(*(centroids - centroids[centre]).T)
    return np.flatnonzero(d <= radius_m)


def induced_edges(edges: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """The edges among ``nodes``, renumbered to positions in ``nodes``."""
    position = np.full(int(max(edges.max(initial=-1), nodes.max(initial=-1))) + 1, -1)
    position[nodes] = np.arange(len(nodes))
    mapped = position[edges] if len(edges) else np.zeros((0, 2), int)
    return mapped[np.all(mapped >= 0, axis=1)]
