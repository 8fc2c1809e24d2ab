"""Block VAE data: city graphs to arrays of encoded blocks, the spatial split, features and augmentation.

One dataset file (``.npz``, read with ``allow_pickle=False``) holds every block of the given cities that is
occupied, or known to be empty, and not cut by the data extent:

* ``slots`` (n, S, 9) the codec's slot grid (``codec.SLOT_FEATURES``),
* ``mask`` (n, 16, 16) which points of the block's axis frame (pos_x, pos_y in [-1, 1]) lie inside it,
* ``frame`` (n, 13) log L, log W, W / L, block area over its rectangle, and 9 axis offsets over W,
* ``split`` (n,) 0 train, 1 validation, 2 test; ``city`` (n,) index into ``cities``; ``block`` (n,) block id;
* ``building`` (n, S) the city's building index each slot encodes (-1 for an empty slot).

**Spatial split**: whole 1 km x 1 km cells of each city go to train (80 %), validation (10 %) or test (10 %),
drawn from the seed and the cell, so neighbouring blocks never straddle train and test.

**Well-mapped cells only**: where a city is mapped incompletely, an empty or half-empty block says nothing
about the real one. A split cell is *well mapped* when at least half of its blocks that are not open land
(``known_reason`` other than ``landuse``) hold buildings and the median ground coverage (footprint area over
block area) of its occupied blocks is at least 5 %. Only blocks of well-mapped cells get a split (are
targets or scored); the others keep split -1 and stay context (``docs/city-graph.md``, section 8).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np
from shapely import vectorized

from ..common.files import atomic_path
from ..common.progress import ProgressCallback, silent
from ..footprints.codec import CodecConfig, F, encode_block
from ..graph.citygraph import CityGraph

MASK_SIDE = 16
AXIS_SAMPLES = 9
SPLIT_CELL_M = 1000.0
SPLIT_SHARES = (0.80, 0.10, 0.10)
TRAIN, VAL, TEST = 0, 1, 2
#: a well-mapped cell: at least this share of its blocks other than open land hold buildings ...
WELL_MAPPED_OCCUPIED_SHARE = 0.5
#: ... and the median ground coverage of its occupied blocks is at least this
WELL_MAPPED_MEDIAN_COVERAGE = 0.05


def split_cells(centroids: np.ndarray) -> np.ndarray:
    """The split cell of each centroid (n, 2): an index 0 .. cells - 1, the ``SPLIT_CELL_M`` squares in
    order of their grid coordinates."""
    cells = np.floor(centroids / SPLIT_CELL_M).astype(np.int64)
    return np.unique(cells, axis=0, return_inverse=True)[1].ravel()


def split_of(city: str, centroids: np.ndarray, seed: int = 0) -> np.ndarray:
    """0 / 1 / 2 (train / validation / test) per block by its 1 km cell, deterministic in the seed.

    The city's cells are shuffled (seeded by the seed and the city name) and dealt out in that order until
    the train, then the validation share of the blocks is reached; the remaining cells are the test set.
    """
    if len(centroids) == 0:
        return np.zeros(0, dtype=np.int64)
    cell_of = split_cells(centroids)
    n_cells = int(cell_of.max()) + 1
    order = np.random.default_rng([seed, zlib.crc32(city.encode())]).permutation(n_cells)
    counts = np.bincount(cell_of, minlength=n_cells)[order]
    before = (np.cumsum(counts) - counts) / len(centroids)          # share of blocks dealt before each cell
    split_of_cell = np.empty(n_cells, dtype=np.int64)
    split_of_cell[order] = np.digitize(before, np.cumsum(SPLIT_SHARES)[:-1])
    return split_of_cell[cell_of]


def axis_frame_mask(block, frame) -> np.ndarray:
    """16 x 16 occupancy of the block over (pos_x, pos_y) in [-1, 1]^2 (rows: pos_y, columns: pos_x)."""
    axis = frame.axis
    centres = (np.arange(MASK_SIDE) + 0.5) / MASK_SIDE * 2.0 - 1.0
    px, py = np.meshgrid(centres, centres)
    s = (px.ravel() + 1.0) / 2.0 * axis.length
    t = py.ravel() * axis.width / 2.0
    xy, _ = axis.from_axis(s, t)
    world = frame.to_world(xy)
    return vectorized.contains(block, world[:, 0], world[:, 1]).reshape(MASK_SIDE, MASK_SIDE).astype(np.float32)


def frame_vector(block, frame) -> np.ndarray:
    axis = frame.axis
    length, width = max(axis.length, 1e-6), max(axis.width, 1e-6)
    cumulative = np.concatenate([[0.0], np.cumsum(axis.segment_lengths)])
    at = np.linspace(0.0, cumulative[-1], AXIS_SAMPLES)
    offsets = np.interp(at, cumulative, axis.points[:, 1]) / width
    rect_area = max((axis.points[:, 0].max() - axis.points[:, 0].min()) * width, 1e-6)
    return np.concatenate([[np.log(length), np.log(width), width / length, min(block.area / rect_area, 2.0)],
                           offsets]).astype(np.float32)


@dataclass
class BlockArrays:
    slots: np.ndarray
    mask: np.ndarray
    frame: np.ndarray
    split: np.ndarray
    city: np.ndarray
    block: np.ndarray
    building: np.ndarray
    cities: List[str]

    FIELDS = ("slots", "mask", "frame", "split", "city", "block", "building")

    def save(self, path: str) -> None:
        with atomic_path(path) as temporary, open(temporary, "wb") as handle:
            np.savez_compressed(handle, cities=np.array(self.cities), **{k: getattr(self, k) for k in self.FIELDS})

    @classmethod
    def load(cls, path: str) -> "BlockArrays":
        with np.load(path, allow_pickle=False) as data:
            return cls(*(data[k] for k in cls.FIELDS), [str(c) for c in data["cities"]])

    def __len__(self) -> int:
        return len(self.slots)


def trainable_blocks(graph: CityGraph) -> np.ndarray:
    """Blocks the BVAE learns from: occupied or known empty, not truncated by the data extent."""
    return np.flatnonzero(graph.known & ~graph.at_edge)


def ground_coverage(graph: CityGraph) -> np.ndarray:
    """(n_blocks,) the footprint area of each block's buildings over the block's area."""
    owner = graph.building_block
    built = np.bincount(owner[owner >= 0], weights=[graph.buildings[i].area for i in np.flatnonzero(owner >= 0)],
                        minlength=graph.n_blocks)
    return built / np.maximum([b.area for b in graph.blocks], 1e-9)


def well_mapped(graph: CityGraph) -> np.ndarray:
    """(n_blocks,) bool: the block lies in a well-mapped split cell (the module docstring's rule)."""
    if graph.n_blocks == 0:
        return np.zeros(0, dtype=bool)
    cell = split_cells(graph.centroids)
    occupied = graph.n_buildings_per_block > 0
    land = np.array([r != "landuse" for r in graph.known_reason], dtype=bool)
    coverage = ground_coverage(graph)
    good = np.zeros(int(cell.max()) + 1, dtype=bool)
    for c in np.unique(cell[occupied]):
        inside = cell == c
        share = occupied[inside & land].sum() / max((inside & land).sum(), 1)
        good[c] = (share >= WELL_MAPPED_OCCUPIED_SHARE
                   and np.median(coverage[inside & occupied]) >= WELL_MAPPED_MEDIAN_COVERAGE)
    return good[cell]


def block_split(graph: CityGraph, seed: int = 0) -> np.ndarray:
    """The split of every block of ``graph``: dealt over its trainable blocks in well-mapped cells, -1 for
    the others (context only)."""
    split = np.full(graph.n_blocks, -1, dtype=np.int64)
    chosen = np.intersect1d(trainable_blocks(graph), np.flatnonzero(well_mapped(graph)))
    split[chosen] = split_of(graph.name, graph.centroids[chosen], seed)
    return split


def encode_graphs(graphs: Sequence[CityGraph], config: CodecConfig = CodecConfig(), seed: int = 0,
                  progress: ProgressCallback = silent,
                  blocks: Optional[Sequence[np.ndarray]] = None) -> BlockArrays:
    """The codec's arrays of every trainable block of each graph (or of the given ``blocks`` per graph)."""
    parts: Dict[str, list] = {k: [] for k in BlockArrays.FIELDS}
    chosen_per_graph = [trainable_blocks(g) if blocks is None else np.asarray(blocks[k], dtype=int)
                        for k, g in enumerate(graphs)]
    total = sum(len(c) for c in chosen_per_graph)
    done = 0
    for c, graph in enumerate(graphs):
        chosen = chosen_per_graph[c]
        split = block_split(graph, seed)[chosen]
        for b, s in zip(chosen, split):
            members = graph.buildings_of(b)
            encoded = encode_block(graph.blocks[b], [graph.buildings[i] for i in members],
                                   graph.heights[members], config)
            parts["slots"].append(encoded.slots)
            parts["mask"].append(axis_frame_mask(graph.blocks[b], encoded.frame))
            parts["frame"].append(frame_vector(graph.blocks[b], encoded.frame))
            parts["split"].append(s)
            parts["city"].append(c)
            parts["block"].append(b)
            lookup = np.append(members, -1)                     # slot index -1 maps to -1
            parts["building"].append(lookup[encoded.building_of_slot])
            done += 1
            if done % 50 == 0:
                progress(done / max(total, 1), f"encoding {graph.name}")
    progress(1.0, "encoded")
    if not parts["slots"]:                      # nothing to learn from (e.g. roads only): empty arrays
        return BlockArrays(np.zeros((0, config.slots, len(F)), np.float32), np.zeros((0, MASK_SIDE, MASK_SIDE),
                           np.float32), np.zeros((0, 4 + AXIS_SAMPLES), np.float32), np.zeros(0, np.int8),
                           np.zeros(0, np.int16), np.zeros(0, np.int32), np.zeros((0, config.slots), np.int32),
                           [g.name for g in graphs])
    return BlockArrays(np.stack(parts["slots"]).astype(np.float32), np.stack(parts["mask"]),
                       np.stack(parts["frame"]), np.array(parts["split"], np.int8), np.array(parts["city"], np.int16),
                       np.array(parts["block"], np.int32), np.stack(parts["building"]).astype(np.int32),
                       [g.name for g in graphs])


# ------------------------------------------------------------------------------------------- model features

def nominal_positions(exists: np.ndarray, rows: int, cols: int, columns: str = "packed") -> np.ndarray:
    """(..., rows * cols, 2) the (pos_x, pos_y) a slot's grid place stands for: buildings sit near it.

    A row says pos_y. With spread columns a column says pos_x; with packed columns the k-th of a row's n
    buildings stands at the k-th of n even places along the axis, -1 + (2 k + 1) / n, so the network
    learns offsets from an even spacing (``exists``: (..., rows * cols), 1 where a slot holds a building).
    """
    r, c = np.divmod(np.arange(rows * cols), cols)
    y = np.broadcast_to(-1.0 + 2.0 * r / max(rows - 1, 1), exists.shape)
    if columns == "spread":
        x = np.broadcast_to(-1.0 + 2.0 * c / max(cols - 1, 1), exists.shape)
    else:
        live = (exists > 0.5).reshape(exists.shape[:-1] + (rows, cols))
        n = np.maximum(live.sum(-1, keepdims=True), 1)
        x = np.where(live, -1.0 + (2.0 * np.arange(cols) + 1.0) / n, 0.0).reshape(exists.shape)
    return np.stack([x, y], axis=-1).astype(np.float32)


@dataclass
class Normaliser:
    """Standardisation of the continuous slot features and log heights, fitted on training slots.

    Positions are taken relative to the slot's nominal position (``nominal_positions``), so the network
    learns the small offset from the grid place rather than the place itself.
    """

    mean: np.ndarray   # (len(CONTINUOUS) + 1,) continuous features then log height
    std: np.ndarray
    rows: int
    cols: int
    columns: str

    @classmethod
    def fit(cls, slots: np.ndarray, rows: int, cols: int, columns: str = "packed") -> "Normaliser":
        live = slots[..., F["exists"]] > 0.5
        values = continuous_raw(slots, nominal_positions(slots[..., F["exists"]], rows, cols, columns))[live]
        mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
        return cls(mean.astype(np.float32), np.maximum(std, 1e-3).astype(np.float32), rows, cols, columns)

    def nominal(self, exists: np.ndarray) -> np.ndarray:
        return nominal_positions(exists, self.rows, self.cols, self.columns)


#: the most a predicted built share may scale a block's decoded sizes, either way
SHARE_SCALE_LIMIT = 1.5
CONTINUOUS_INDEX = [F[k] for k in ("pos_x", "pos_y", "size_x", "size_y", "rotation", "fill")]


def continuous_raw(slots: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """(..., 7): the six continuous slot features (positions minus nominal) and log(height) (NaN: unknown)."""
    height = slots[..., F["height"]]
    with np.errstate(invalid="ignore", divide="ignore"):
        log_height = np.where(height > 0, np.log(np.maximum(height, 1e-3)), np.nan)
    values = slots[..., CONTINUOUS_INDEX].copy()
    values[..., :2] -= nominal
    return np.concatenate([values, log_height[..., None]], axis=-1)


def built_share(slots: np.ndarray) -> np.ndarray:
    """(n,) each block's built area in its frame's units (length x width = 1): the sum over existing slots of
    size_x * size_y * fill (every shape template has the area its fill says: ``codec.template``)."""
    live = slots[..., F["exists"]] > 0.5
    filled = np.clip(slots[..., F["fill"]], 0.05, 1.0)
    return (slots[..., F["size_x"]] * slots[..., F["size_y"]] * filled * live).sum(-1)


def model_inputs(slots: np.ndarray, norm: Normaliser) -> Dict[str, np.ndarray]:
    """Network inputs and targets from raw slots: features (.., 15) and the loss targets."""
    exists = (slots[..., F["exists"]] > 0.5).astype(np.float32)
    raw = (continuous_raw(slots, norm.nominal(exists)) - norm.mean) / norm.std
    height_known = np.isfinite(raw[..., -1]) & (exists > 0.5)
    raw = np.where(np.isfinite(raw), raw, 0.0) * exists[..., None]
    shape = np.clip(np.round(slots[..., F["shape"]]), 0, 5).astype(np.int64)
    one_hot = np.eye(6, dtype=np.float32)[shape] * exists[..., None]
    features = np.concatenate([exists[..., None], raw, height_known[..., None].astype(np.float32), one_hot], -1)
    share = built_share(slots)
    return {"features": features.astype(np.float32), "exists": exists, "continuous": raw[..., :6].astype(np.float32),
            "height": raw[..., 6].astype(np.float32), "height_known": height_known, "shape": shape,
            "log_share": np.log(np.maximum(share, 1e-6)).astype(np.float32), "built": share > 0}


def slots_from_outputs(exists_logit: np.ndarray, continuous: np.ndarray, shape_logits: np.ndarray,
                       height: np.ndarray, norm: Normaliser, threshold: float = 0.5,
                       log_share: Optional[np.ndarray] = None) -> np.ndarray:
    """Raw slot grids (n, S, 9) from decoder outputs (inverse of ``model_inputs``); with ``log_share`` (n,),
    a predicted log ``built_share`` per block, each block's sizes are scaled by one factor so that its decoded
    built share equals it (by at most a factor of 1.5 either way)."""
    n, s = exists_logit.shape
    slots = np.zeros((n, s, len(F)), dtype=np.float32)
    slots[..., F["exists"]] = (1.0 / (1.0 + np.exp(-exists_logit)) >= threshold)
    values = np.concatenate([continuous, height[..., None]], -1) * norm.std + norm.mean
    values[..., :2] += norm.nominal(slots[..., F["exists"]])
    slots[..., CONTINUOUS_INDEX] = values[..., :6]
    slots[..., F["fill"]] = np.clip(slots[..., F["fill"]], 0.05, 1.0)
    slots[..., F["rotation"]] = np.clip(slots[..., F["rotation"]], -1.0, 1.0)
    slots[..., F["size_x"]] = np.maximum(slots[..., F["size_x"]], 1e-4)
    slots[..., F["size_y"]] = np.maximum(slots[..., F["size_y"]], 1e-4)
    slots[..., F["shape"]] = shape_logits.argmax(-1)
    slots[..., F["height"]] = np.exp(values[..., 6])
    if log_share is not None:
        decoded = built_share(slots)
        scale = np.sqrt(np.exp(log_share) / np.maximum(decoded, 1e-9))
        scale = np.where(decoded > 0, np.clip(scale, 1 / SHARE_SCALE_LIMIT, SHARE_SCALE_LIMIT), 1.0).astype(np.float32)
        slots[..., F["size_x"]] *= scale[:, None]
        slots[..., F["size_y"]] *= scale[:, None]
    return slots


# ------------------------------------------------------------------------------------------- augmentation

#: L corner index under a flip along x (pos_x -> -pos_x) and across (pos_y -> -pos_y); 0 rect, 5 courtyard
FLIP_X_SHAPE = np.array([0, 2, 1, 4, 3, 5])
FLIP_Y_SHAPE = np.array([0, 4, 3, 2, 1, 5])


def pack_rows(grid: np.ndarray) -> np.ndarray:
    """Move each row's live slots to its first columns, keeping their order: (n, rows, cols, F)."""
    live = grid[..., F["exists"]] > 0.5
    order = np.argsort(~live, axis=2, kind="stable")
    return np.take_along_axis(grid, order[..., None], axis=2)


def flip(slots: np.ndarray, mask: np.ndarray, frame: np.ndarray, rows: int, cols: int, along: bool,
         across: bool, columns: str = "packed"):
    """Mirror blocks in their canonical frame: positions and rotations negated, the grid and mask mirrored
    (packed rows are packed again after a flip along the axis)."""
    slots, mask, frame = slots.copy(), mask.copy(), frame.copy()
    grid = slots.reshape(len(slots), rows, cols, -1)
    if along:
        grid = grid[:, :, ::-1]
        if columns == "packed":
            grid = pack_rows(grid)
        grid[..., F["pos_x"]] *= -1
        grid[..., F["rotation"]] *= -1
        grid[..., F["shape"]] = FLIP_X_SHAPE[grid[..., F["shape"]].astype(int)]
        mask = mask[:, :, ::-1]
        frame[:, 4:] = frame[:, 4:][:, ::-1]
    if across:
        grid = grid[:, ::-1]
        grid[..., F["pos_y"]] *= -1
        grid[..., F["rotation"]] *= -1
        grid[..., F["shape"]] = FLIP_Y_SHAPE[grid[..., F["shape"]].astype(int)]
        mask = mask[:, ::-1]
        frame[:, 4:] *= -1
    return np.ascontiguousarray(grid.reshape(slots.shape)), np.ascontiguousarray(mask), frame


def drop_buildings(slots: np.ndarray, rows: int, cols: int, share: float, rng: np.random.Generator,
                   columns: str = "packed") -> np.ndarray:
    """Blocks with each building removed at random with probability ``share`` (a layout with fewer buildings
    is still a valid layout of the block); packed rows are packed again."""
    slots = slots.copy()
    gone = (slots[..., F["exists"]] > 0.5) & (rng.random(slots.shape[:2]) < share)
    slots[gone] = 0.0
    if columns == "packed":
        slots = pack_rows(slots.reshape(len(slots), rows, cols, -1)).reshape(slots.shape)
    return np.ascontiguousarray(slots)
