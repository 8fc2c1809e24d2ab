"""Stage 4: assign each building to one block, and decide which blocks have known building data.

Assignment rule: a building belongs to the face that contains the centroid of its outer ring. A building
whose face is not a block (small, huge, sliver, water) or that lies in no face is unassigned
(``block_id`` NULL). A building with less than ``STRADDLE_SHARE`` of its area inside its block straddles a
road: it stays assigned and is reported.

Known / unknown (``known_policy``): a block with buildings is known. An empty block is known to be
empty when at least ``green_share`` of it is park, green or other unbuilt land use, or when at least
``mapped_neighbour_share`` of its adjacent blocks hold buildings (mapped surroundings: the emptiness is
real); otherwise its building data is unknown (unmapped, as in most of Vancouver 2015). The user can
override this for all empty blocks (``known`` or ``unknown``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np
from shapely.prepared import prep
from shapely.geometry import Polygon

from ..common.geometry import Rings, areas_centroids, outer_rings, points_in_polygons

STRADDLE_SHARE = 0.5
KNOWN_POLICIES = ("auto", "known", "unknown")


@dataclass(frozen=True)
class KnownOptions:
    policy: str = "auto"
    green_share: float = 0.5
    mapped_neighbour_share: float = 0.75


def building_centroids(buildings: Sequence[Polygon], rings: Optional[Rings] = None) -> np.ndarray:
    """Centroid of each building's outer ring, (n, 2); ``rings``: those rings where already made (used
    when they are as many as the buildings)."""
    if len(buildings) == 0:
        return np.zeros((0, 2))
    if rings is None or len(rings.counts) != len(buildings):
        rings = outer_rings(buildings)
    return areas_centroids(rings)[:, 1:]


def assign_to_faces(faces: Sequence[Polygon], centroids: np.ndarray) -> np.ndarray:
    """Index of the face that holds each centroid, -1 for none."""
    return points_in_polygons(faces, centroids[:, 0], centroids[:, 1])


def inside_shares(blocks: Sequence[Polygon], buildings: Sequence[Polygon], owner: np.ndarray) -> np.ndarray:
    """Share of each assigned building's area inside its block (1.0 for unassigned ones)."""
    share = np.ones(len(buildings))
    for b in np.unique(owner[owner >= 0]):
        boundary = prep(blocks[b].boundary)
        for i in np.flatnonzero(owner == b):
            if boundary.intersects(buildings[i]):
                area = buildings[i].area
                share[i] = buildings[i].intersection(blocks[b]).area / area if area > 0 else 1.0
    return share


def known_blocks(n_buildings: np.ndarray, green_share: np.ndarray, edges: np.ndarray,
                 options: KnownOptions = KnownOptions()) -> Tuple[np.ndarray, List[str]]:
    """Whether each block's building data is known, and the evidence for it."""
    if options.policy not in KNOWN_POLICIES:
        raise ValueError(f"known policy must be one of {KNOWN_POLICIES}, not {options.policy!r}")
    n = len(n_buildings)
    occupied = n_buildings > 0
    degree = np.bincount(edges.ravel(), minlength=n) if len(edges) else np.zeros(n, int)
    occupied_neighbours = np.zeros(n)
    if len(edges):
        np.add.at(occupied_neighbours, edges[:, 0], occupied[edges[:, 1]])
        np.add.at(occupied_neighbours, edges[:, 1], occupied[edges[:, 0]])
    neighbour_share = np.divide(occupied_neighbours, degree, out=np.zeros(n), where=degree > 0)
    known = np.zeros(n, dtype=bool)
    reason = []
    for i in range(n):
        if occupied[i]:
            known[i], why = True, "buildings"
        elif options.policy != "auto":
            known[i], why = options.policy == "known", "user"
        elif green_share[i] >= options.green_share:
            known[i], why = True, "landuse"
        elif neighbour_share[i] >= options.mapped_neighbour_share:
            known[i], why = True, "neighbours"
        else:
            known[i], why = False, "unmapped"
        reason.append(why)
    return known, reason


#: why a block may be known to be empty that makes it open space: land use (parks, water, cemeteries,
#: pitches: ``known_blocks``); such blocks receive no generated building unless asked for
OPEN_SPACE_REASONS = ("landuse",)


def open_space_blocks(graph) -> np.ndarray:
    """Blocks of a ``CityGraph`` without buildings that the data marks as open space (bool per block); here,
    free of torch, so that the layout stage and QGIS's Evaluate layout share the one rule."""
    reason = np.asarray(graph.known_reason, dtype=object)
    return (graph.n_buildings_per_block == 0) & np.asarray(graph.known, dtype=bool) & np.isin(reason, OPEN_SPACE_REASONS)
