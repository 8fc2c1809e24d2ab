"""``bvae-eval``: the paper's Tab. 2 on held-out blocks: the BVAE, DIM-Q at several L, and the baselines.

Rows: ``bvae`` decodes the continuous mu; ``dimq_lL`` decodes the de-quantised mu (L equal-percentile bins
per dimension) plus a sigma drawn from the training bank times standard normal noise, as COHO samples;
``kmeans`` replaces mu by the nearest of K cluster centres of the training mu; ``vq`` by the nearest entry
of a codebook trained through the frozen decoder (``vq.py``); ``dimq_lL_tidied`` is the shipped codebook's
row with the footprints tidied as generation writes them (inside the block, no overlaps); ``bvae_refined``
and ``dimq_lL_refined`` start from mu refined through the decoder (``refine_mu``). Each row gives the
six codec metrics (``metrics.py``) against the real buildings of the blocks, so codec losses count too;
``codec`` is the codec's own round trip of the same blocks (their slot grids decoded without the BVAE), the
floor every other row is compared with. Each row also gives ``added``: its metrics minus the codec's, with
a 95 % interval from a paired bootstrap over whole 1 km split cells (``BOOTSTRAP_RESAMPLES`` resamples,
the same cells for both rows).
"""

from __future__ import annotations

from typing import Callable, Dict, Optional, Sequence

import numpy as np

from ..common.errors import InputError
from ..footprints.codec import block_frame, decode_block_rings
from ..footprints.tidy import block_footprints
from ..graph.citygraph import CityGraph
from ..models.bvae_data import BlockArrays, TEST, TRAIN, VAL, encode_graphs, split_cells
from ..models.bvae_model import LoadedBVAE, decode_latents, encode_all, refine_mu
from ..models.dimq import DimQ, sigma_noise
from .metrics import METRIC_KEYS, ReconstructionMetrics, metric_values


#: ``split`` for every scored block of the cities (a held-out city: all its well-mapped cells)
ALL = -2
SPLIT_NAMES = {TEST: "test", VAL: "validation", ALL: "well-mapped"}
BOOTSTRAP_RESAMPLES = 1000


def cell_sums(graphs: Sequence[CityGraph], arrays: BlockArrays, index: np.ndarray, slots: np.ndarray,
              loaded: LoadedBVAE, tidy: bool = False) -> Dict[tuple, np.ndarray]:
    """Per 1 km split cell (city, cell), the metric sums (``ReconstructionMetrics.sums``) of decoded slot
    grids against the real buildings of their blocks; ``tidy``: of the footprints as generation writes them
    (moved inside or cut to the block, overlaps removed: ``tidy.block_footprints``)."""
    cells_of = {}
    per_cell: Dict[tuple, ReconstructionMetrics] = {}
    for k, i in enumerate(index):
        c = int(arrays.city[i])
        graph = graphs[c]
        b = int(arrays.block[i])
        members = graph.buildings_of(b)
        if len(members) == 0:
            continue
        if c not in cells_of:
            cells_of[c] = split_cells(graph.centroids)
        metrics = per_cell.setdefault((c, int(cells_of[c][b])), ReconstructionMetrics())
        real = [graph.buildings[m] for m in members]
        frame = block_frame(graph.blocks[b], loaded.codec)
        rings = decode_block_rings(frame, slots[k], loaded.codec.cols)
        footprints, kept = block_footprints(graph, b, rings, tidy)
        heights, live = rings.heights[kept], rings.live[kept]
        # the slot a real building was encoded in says which real building a decoded slot stands for
        position = {int(m): n for n, m in enumerate(members)}
        pairs = [(position[int(arrays.building[i, s])], j) for j, s in enumerate(live) if arrays.building[i, s] >= 0]
        metrics.add_block(graph.blocks[b], real, graph.heights[members], footprints, heights,
                          np.array(pairs, dtype=np.int64).reshape(-1, 2))
    return {key: m.sums() for key, m in per_cell.items()}


def summed(sums: Dict[tuple, np.ndarray]) -> Dict[str, float]:
    """The six metrics of every cell's blocks together."""
    values = metric_values(np.sum(list(sums.values()), axis=0)) if sums else np.zeros(len(METRIC_KEYS))
    return dict(zip(METRIC_KEYS, values.tolist()))


def added_error(row: Dict[tuple, np.ndarray], floor: Dict[tuple, np.ndarray], resamples: int = BOOTSTRAP_RESAMPLES,
                seed: int = 0) -> Dict[str, list]:
    """Per metric: [added, low, high], the row's metric minus the floor's over all cells and the 2.5 / 97.5
    percentiles of that difference over a paired bootstrap of the cells (the same cells drawn for both)."""
    keys = sorted(row)
    a, b = np.array([row[k] for k in keys]), np.array([floor[k] for k in keys])
    counts = np.random.default_rng(seed).multinomial(len(keys), np.full(len(keys), 1.0 / len(keys)), size=resamples)
    difference = metric_values(counts @ a) - metric_values(counts @ b)
    point = metric_values(a.sum(0)) - metric_values(b.sum(0))
    low, high = np.percentile(difference, [2.5, 97.5], axis=0)
    return {k: [float(point[j]), float(low[j]), float(high[j])] for j, k in enumerate(METRIC_KEYS)}


def layout_metrics(graphs: Sequence[CityGraph], arrays: BlockArrays, index: np.ndarray, slots: np.ndarray,
                   loaded: LoadedBVAE, tidy: bool = False) -> Dict[str, float]:
    """The six metrics of decoded slot grids against the real buildings of their blocks (``cell_sums``)."""
    return summed(cell_sums(graphs, arrays, index, slots, loaded, tidy))


def evaluate_bvae(loaded: LoadedBVAE, graphs: Sequence[CityGraph], train_arrays: Optional[BlockArrays] = None,
                  levels: Sequence[int] = (5, 10, 20, 30), kmeans_k: int = 256, vq_epochs: int = 5, seed: int = 0,
                  split: int = TEST, progress: Callable[[float, str], None] = lambda f, m: None,
                  refine_steps: int = 0) -> Dict[str, Dict]:
    """Every row of Tab. 2 on the ``split`` blocks (occupied ones; ``ALL``: every well-mapped one) of
    ``graphs``, the ``codec`` row and each row's error added to it; with ``refine_steps`` also
    ``bvae_refined`` and ``dimq_lL_refined``: mu refined by that many steps through the decoder
    (``refine_mu``; ``bvae-eval`` asks for ``REFINE_STEPS``). The DIM-Q rows at other L, k-means and VQ
    learn from the training-cell blocks of ``train_arrays`` (default: those of ``graphs``)."""
    arrays = encode_graphs(graphs, loaded.codec, seed=seed)
    scored = arrays.split >= 0 if split == ALL else arrays.split == split
    index = np.flatnonzero(scored & (arrays.slots[..., 0].sum(1) > 0))
    names = ", ".join(g.name or "?" for g in graphs)
    if len(index) == 0:
        occupied = int((arrays.slots[..., 0].sum(1) > 0).sum()) if len(arrays) else 0
        raise InputError(f"no occupied block of {names} lies in the held-out {SPLIT_NAMES.get(split, split)} cells "
                         f"({occupied} occupied blocks in all): nothing to score; give a city with buildings "
                         f"(spread over more than a few 1 km cells)")
    train_source = train_arrays if train_arrays is not None else arrays
    train_index = np.flatnonzero(train_source.split == TRAIN)
    if len(train_index) < 2:
        raise InputError(f"fewer than two blocks of {names} lie in the training cells: the DIM-Q and k-means rows need "
                         f"their codes; give a larger city, or the training blocks (--train-blocks)")
    rng = np.random.default_rng(seed)
    mu, _ = encode_all(loaded.model, arrays, index, loaded.norm, loaded.codec)
    train_mu, _ = encode_all(loaded.model, train_source, train_index, loaded.norm, loaded.codec)
    rows: Dict[str, np.ndarray] = {"bvae": mu}
    noise = sigma_noise(loaded.sigma_bank, len(index), rng)
    for level in levels:
        dimq = loaded.dimq if level == loaded.dimq.levels else DimQ.fit(train_mu, level)
        rows[f"dimq_l{level}"] = dimq.dequantise(dimq.quantise(mu)) + noise
    if refine_steps > 0:                 # the encoder's gap: mu refined through the frozen decoder
        refined = refine_mu(loaded.model, arrays, index, mu, loaded.norm, loaded.codec, steps=refine_steps)
        rows["bvae_refined"] = refined
        rows[f"dimq_l{loaded.dimq.levels}_refined"] = loaded.dimq.dequantise(loaded.dimq.quantise(refined)) + noise
    from sklearn.cluster import KMeans
    k = min(kmeans_k, max(2, len(train_mu) // 4))
    kmeans = KMeans(n_clusters=k, n_init=3, random_state=seed).fit(train_mu)
    rows["kmeans"] = kmeans.cluster_centers_[kmeans.predict(mu)] + noise
    if vq_epochs > 0:
        from ..models.vq import nearest_code, train_codebook
        codebook = train_codebook(loaded, train_source, train_index, size=kmeans_k, epochs=vq_epochs, seed=seed)
        rows["vq"] = codebook[nearest_code(mu, codebook)] + noise
    floor = cell_sums(graphs, arrays, index, arrays.slots[index], loaded)
    sums = {"codec": floor}
    tidied = f"dimq_l{loaded.dimq.levels}"
    for n, (name, z) in enumerate(rows.items()):
        slots = decode_latents(loaded, arrays, index, z)
        sums[name] = cell_sums(graphs, arrays, index, slots, loaded)
        if name == tidied:                   # the shipped codebook as generation writes its footprints
            sums[name + "_tidied"] = cell_sums(graphs, arrays, index, slots, loaded, tidy=True)
        progress((n + 1) / len(rows), name)
    results = {}
    for name, row_sums in sums.items():
        by_city = {graphs[c].name: summed({k: v for k, v in row_sums.items() if k[0] == c})
                   for c in sorted({k[0] for k in row_sums})}
        results[name] = {**summed(row_sums), "n_test_blocks": int(len(index)), "n_cells": len(row_sums),
                         "added": added_error(row_sums, floor, seed=seed),
                         "bootstrap_resamples": BOOTSTRAP_RESAMPLES, "by_city": by_city}
        if name.endswith("_refined"):
            results[name]["refine_steps"] = int(refine_steps)
    return results
