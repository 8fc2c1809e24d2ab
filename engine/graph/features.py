"""Stage 5: the paper's block shape and location features s_i (Sec. 3.1).

* ``s_aspect``: long side over short side of the block's minimum rotated rectangle (>= 1);
* ``s_area``: block area in m2;
* ``s_convexity``: block area over the area of its convex hull (in (0, 1]);
* ``s_centroid_dist``: distance from the block centroid to the city centroid (the area-weighted mean of
  block centroids) over the city's extent (the largest such distance), so in [0, 1].
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from shapely.geometry import Polygon

from ..common.geometry import areas_centroids, exterior_rings


FEATURE_NAMES = ("s_aspect", "s_area", "s_convexity", "s_centroid_dist")


def block_centroids(blocks: Sequence[Polygon]) -> np.ndarray:
    """(n, 2) area centroids of the blocks (holes taken into account)."""
    centres = areas_centroids(exterior_rings(blocks))[:, 1:]
    for i, block in enumerate(blocks):
        if block.interiors:
            centres[i] = block.centroid.coords[0]
    return centres


def shape_features(blocks: Sequence[Polygon], rects: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """The (n, 4) matrix of s_i, columns in ``FEATURE_NAMES`` order; ``rects`` from ``min_area_rects``."""
    n = len(blocks)
    if n == 0:
        return np.zeros((0, 4))
    area = np.array([b.area for b in blocks])
    hull = np.array([b.convex_hull.area for b in blocks])
    aspect = np.minimum(np.divide(rects[:, 3], rects[:, 4], out=np.full(n, 1e6), where=rects[:, 4] > 0), 1e6)
    city_centre = (centroids * area[:, None]).sum(axis=0) / area.sum()
    dist = np.hypot(*(centroids - city_centre).T)
    extent = dist.max()
    relative = dist / extent if extent > 0 else np.zeros(n)
    return np.column_stack([aspect, area, area / np.maximum(hull, 1e-12), relative])
