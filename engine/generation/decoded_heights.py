"""Heights the block VAE reads from a building's footprint and its block, for a city where no height is known.

Where a city has no tagged height and no levels (Monaco's extract, 99 % of Vancouver's), the regressor of
``engine.generation.heights`` has nothing to learn from. The block VAE has learnt heights from the cities that have
them: each block holding buildings to fill is encoded with every height hidden (as a block of such a
city is), its own code decoded, and each building takes the height its slot decodes to. A building the
codec left out of its block's slots (more buildings than slots) takes the median of its block's decoded
heights; a building in no block takes the median of its city's decoded block medians. Measured against the flat default in docs/heights.md (``studies/height_study.py
--bvae``).
"""

from __future__ import annotations

import copy

import numpy as np

from ..footprints.codec import F
from ..graph.citygraph import CityGraph
from ..models.bvae_data import encode_graphs
from ..models.bvae_model import LoadedBVAE, decode_latents, encode_all

#: the lowest and highest height the block VAE's reading may give, m (a decoded log height far outside the
#: training heights is clipped here)
HEIGHT_RANGE_M = (2.0, 150.0)


def decoded_heights(graph: CityGraph, bvae: LoadedBVAE, targets: np.ndarray) -> np.ndarray:
    """The block VAE's height for each building of ``targets`` (indices into the graph's buildings),
    every height of the city hidden from its encoder (the module docstring); NaN where the city has no
    block holding buildings it can encode."""
    targets = np.asarray(targets, dtype=np.int64)
    block_of = graph.building_block[targets]
    blocks = np.unique(block_of[block_of >= 0])
    out = np.full(len(targets), np.nan)
    if len(blocks) == 0:
        return out
    arrays = encode_graphs([graph], bvae.codec, blocks=[blocks])
    hidden = copy.copy(arrays)
    hidden.slots = arrays.slots.copy()
    hidden.slots[..., F["height"]] = 0.0                       # 0: unknown, as an untagged building
    index = np.arange(len(arrays))
    mu, _ = encode_all(bvae.model, hidden, index, bvae.norm, bvae.codec)
    slots = decode_latents(bvae, hidden, index, mu)
    decoded = np.clip(slots[..., F["height"]], *HEIGHT_RANGE_M)
    per_building = np.full(len(graph.buildings), np.nan)
    block_median = np.full(graph.n_blocks, np.nan)
    for row, block in enumerate(arrays.block):
        live = arrays.building[row] >= 0
        per_building[arrays.building[row][live]] = decoded[row][live]
        if live.any():
            block_median[block] = float(np.median(decoded[row][live]))
    out = per_building[targets]
    in_block = np.isnan(out) & (block_of >= 0)
    out[in_block] = block_median[block_of[in_block]]
    known = np.isfinite(block_median)
    if known.any():
        out[np.isnan(out)] = float(np.median(block_median[known]))
    return out
