"""Generated heights calibrated to the heights a city already has.

The block VAE learnt its heights mostly from Queens' houses (docs/bvae.md), so in a city of taller buildings
its generated heights are too low, even where half the city is known. Where a layout keeps at least
``MIN_KNOWN`` buildings with a real height (tagged, or from levels), each generated building's height is
set from the known heights around it and the model's own variation:

    log h = log(median of the NEIGHBOURS nearest known heights) + STRENGTH * (log h_model - log m)

where ``m`` is the median of the layout's generated heights. The level comes from the city, the variation
(taller for a larger footprint in a denser block, as the block VAE reads it) from the model, at a quarter of
its log spread: the model's variation tells real heights apart only weakly, and more of it costs accuracy.
``height_src`` then says ``calibrated``. ``STRENGTH`` and ``NEIGHBOURS`` were chosen on training cities
and are measured on the held-out ones in docs/heights.md (``studies/height_calibration_study.py``).

Where the user gives a typical height (``level_layout_heights``), it is the level of every generated
building, whatever the city knows and whether or not the calibration is asked for, and the model's
variation is kept in full (``TYPICAL_STRENGTH``): the
block VAE's heights scaled so that their median is the typical height. ``height_src`` says ``typical
height``. Chosen on training cities generated from roads (``studies/typical_height_study.py``,
docs/heights.md): with nothing known around, the spread of real heights matters more than the little the
model's variation says about which block is the tall one.
"""

from __future__ import annotations

from typing import Sequence, Union

import numpy as np
from scipy.spatial import cKDTree

from ..common.geometry import areas_centroids, exterior_rings
from .heights import MIN_HEIGHT_M, MIN_KNOWN

#: how much of the model's log-height variation a calibrated height keeps (0: the local median alone)
STRENGTH = 0.25
#: ... and of its variation around a typical height the user gives (1: all of it)
TYPICAL_STRENGTH = 1.0
#: no height set around a typical height is taller than the tallest building ever built (828 m)
TALLEST_M = 830.0
#: the known heights nearest to a generated building whose median sets its level
NEIGHBOURS = 16
#: ``height_src`` words of kept buildings whose height is real
REAL_SOURCES = ("tagged", "levels")
#: ``height_src`` of a calibrated generated height, and of one set around the user's typical height
CALIBRATED, TYPICAL = "calibrated", "typical height"


def calibrated_heights(model: np.ndarray, generated_xy: np.ndarray, known: np.ndarray, known_xy: np.ndarray,
                       strength: float = STRENGTH, neighbours: int = NEIGHBOURS) -> np.ndarray:
    """The calibrated heights (module docstring) of generated buildings with heights ``model`` at
    ``generated_xy``, from the ``known`` heights at ``known_xy``."""
    k = min(neighbours, len(known))
    _, nearest = cKDTree(known_xy).query(generated_xy, k=k)
    level = np.median(np.asarray(known, dtype=float)[np.reshape(nearest, (len(model), k))], axis=1)
    return leveled_heights(model, level, strength)


def leveled_heights(model: np.ndarray, level: Union[float, np.ndarray], strength: float = STRENGTH) -> np.ndarray:
    """Heights at ``level`` (one per building, or one for all) that keep ``strength`` of the ``model``
    heights' log variation around their median (module docstring)."""
    model = np.maximum(np.asarray(model, dtype=float), 1e-3)
    if len(model) == 0:
        return model
    return np.exp(np.log(level) + strength * (np.log(model) - np.log(np.median(model))))


def calibrate_layout_heights(footprints: Sequence, heights: list, height_sources: list, origins: Sequence[int],
                             strength: float = STRENGTH, neighbours: int = NEIGHBOURS) -> int:
    """Calibrate, in place, the heights of a layout's generated buildings (``origins`` < 0) where at least
    ``MIN_KNOWN`` kept ones have a real height (``REAL_SOURCES``); their ``height_sources`` become
    ``CALIBRATED``. Returns how many were calibrated (0: too few known heights, or nothing generated)."""
    origin = np.asarray(origins)
    value = np.asarray(heights, dtype=float)
    generated = np.flatnonzero((origin < 0) & np.isfinite(value))
    real = np.flatnonzero((origin >= 0) & np.isin(np.asarray(height_sources, dtype=object), REAL_SOURCES)
                          & np.isfinite(value) & (value > 0))
    if len(generated) == 0 or len(real) < MIN_KNOWN:
        return 0
    rows = np.concatenate([generated, real])
    xy = areas_centroids(exterior_rings([footprints[int(i)] for i in rows]))[:, 1:3].reshape(-1, 2)
    new = calibrated_heights(value[generated], xy[:len(generated)], value[real], xy[len(generated):], strength,
                             neighbours)
    for i, h in zip(generated, new):
        heights[i] = float(h)
        height_sources[i] = CALIBRATED
    return len(generated)


def level_layout_heights(heights: list, height_sources: list, origins: Sequence[int], typical: float,
                         strength: float = TYPICAL_STRENGTH) -> int:
    """Set, in place, the heights of a layout's generated buildings (``origins`` < 0) around the ``typical``
    height (``leveled_heights``, within ``MIN_HEIGHT_M`` and ``TALLEST_M``, so that their median stays the
    typical height); their ``height_sources`` become ``TYPICAL``. Returns how many were set."""
    value = np.asarray(heights, dtype=float)
    generated = np.flatnonzero((np.asarray(origins) < 0) & np.isfinite(value))
    leveled = np.clip(leveled_heights(value[generated], typical, strength), MIN_HEIGHT_M, TALLEST_M)
    for i, h in zip(generated, leveled):
        heights[i] = float(h)
        height_sources[i] = TYPICAL
    return len(generated)
