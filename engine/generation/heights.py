"""Heights for buildings that have none: predicted from their footprint and context.

Most OSM buildings carry no height (Vancouver 99 %, Monaco 100 % of the shared extracts). A building
without one gets, in this order: its levels times the storey height where ``building:levels`` is tagged
(``sources.building_height``), else a prediction of a gradient-boosted regressor (xgboost) fitted on the
same city's buildings whose height is known, from what is known around it:

* its footprint: area, compactness (perimeter over the square root of the area), elongation;
* its block: the block's shape features s_i, its building count and how much of it is built over;
* its context: the median known height in its block and in the adjacent blocks, the median of the
  ``NEIGHBOURS`` nearest known heights and the distance to the nearest, the city's median known height.

Training rows see their context as a building to predict would: their own height is never a feature, and
a share of the known blocks are treated as unknown while their rows' features are computed
(``HIDDEN_BLOCK_SHARE``), since a building to fill often stands in a block where nothing is known. The
regressor learns the log ratio of a height to the city median. Levels are one of its features only
where some building to fill has them: elsewhere the rows without levels it learns from are those with a
tagged height, often landmarks, and it would give their heights to every building to fill.

It is used only where it earns its place: fitted once more with ``VALIDATION_SHARE`` of the city's known
blocks held out, it must beat the better of two medians there by ``MIN_GAIN``: the city median, and the
nearby median (the other known heights of the building's block, else of its adjacent blocks). Otherwise
that better median is used, as in a city with fewer than ``MIN_KNOWN`` known heights (the city median).
Where nothing is known, a ``fallback`` reading (the block VAE's, ``engine.generation.decoded_heights``) is
used where the caller gives one, else ``DEFAULT_HEIGHT_M``. ``height_src`` then says ``predicted``,
``nearby median``, ``city median``, ``block VAE`` or ``default``.

Measured in docs/heights.md (``studies/height_study.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from ..common.geometry import Rings, areas_centroids, exterior_rings, min_area_rects
from ..common.runtime import available_cores
from ..graph.citygraph import CityGraph

#: fewer known heights than this in a city: no regressor is fitted (its median is used)
MIN_KNOWN = 30
#: a building's height where its city has no known height at all (the median of the shared cities' tagged
#: heights is about this: docs/heights.md)
DEFAULT_HEIGHT_M = 7.0
#: the lowest height predicted, m
MIN_HEIGHT_M = 2.0
#: share of the known blocks held out to choose the method, and by how much the regressor must beat the
#: better of the two medians there (relative MAE) to be used
VALIDATION_SHARE, MIN_GAIN = 0.3, 0.05
#: ``height_src`` of the two medians
CITY_MEDIAN, NEARBY_MEDIAN = "city median", "nearby median"
#: share of the known blocks treated as unknown when the training rows' features are computed
HIDDEN_BLOCK_SHARE = 0.5
#: nearest known buildings whose heights the context averages
NEIGHBOURS = 8
#: what a city without any known height is given instead of the default, where the caller has it: the
#: heights of buildings (indices) as another model reads them, NaN where it cannot
Fallback = Callable[[np.ndarray], np.ndarray]
#: ``height_src`` of a height from the fallback
FALLBACK_SOURCE = "block VAE"
FEATURE_NAMES = ("log_area", "compactness", "elongation", "s_aspect", "s_area", "s_convexity", "s_centroid_dist",
                 "log_block_buildings", "block_coverage", "block_median", "adjacent_median", "nearest_median",
                 "log_nearest_distance", "city_median", "levels")


@dataclass(frozen=True)
class HeightOptions:
    """How a city's missing heights are predicted."""

    seed: int = 0
    trees: int = 200
    max_rows: int = 20000            # training rows drawn at most (time grows with them; accuracy hardly)
    depth: int = 5
    learning_rate: float = 0.05
    min_child_weight: float = 20.0   # rows a leaf needs: keeps a small city's trees from chasing single buildings
    base: str = "city"               # what the regressor corrects: context_base
    context: bool = True             # the known heights around a building as features
    use_levels: bool = True          # levels as a feature of the regressor where a target has them


def footprint_features(polygons: Sequence[Polygon], rings: Rings) -> np.ndarray:
    """(k, 3) log area, compactness (perimeter over the square root of the area) and elongation (long over
    short side of the minimum-area rectangle along the outer ring's edges), vectorised over the buildings."""
    rects = min_area_rects(rings)
    area = np.array([max(b.area, 1e-6) for b in polygons])
    perimeter = np.array([b.length for b in polygons])
    elongation = rects[:, 3] / np.maximum(rects[:, 4], 1e-3)
    return np.column_stack([np.log(area), perimeter / np.sqrt(area), elongation]).reshape(-1, 3)


@dataclass
class HeightContext:
    """What the features of one city need, computed once: footprints, centroids, block statistics."""

    footprint: np.ndarray
    centroids: np.ndarray
    block_stats: np.ndarray          # (n_blocks, 6): s_i, log building count, coverage

    @classmethod
    def of(cls, graph: CityGraph) -> "HeightContext":
        polygons = list(graph.buildings)
        rings = exterior_rings(polygons)
        footprint = footprint_features(polygons, rings)
        counts = graph.n_buildings_per_block
        built = np.zeros(graph.n_blocks)
        assigned = graph.building_block >= 0
        np.add.at(built, graph.building_block[assigned], np.exp(footprint[assigned, 0]))
        block_area = np.array([max(b.area, 1e-6) for b in graph.blocks])
        stats = np.column_stack([graph.features, np.log1p(counts), np.minimum(built / block_area, 1.0)])
        return cls(footprint, areas_centroids(rings)[:, 1:3].reshape(-1, 2), stats)


def _median_without(sorted_values: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The median of ``sorted_values`` without the element at each of ``positions`` (NaN if none is left)."""
    m = len(sorted_values) - 1
    if m == 0:
        return np.full(len(positions), np.nan)
    def at(j):                                   # element j of the values with ``positions`` taken out
        return sorted_values[np.where(j < positions, j, j + 1)]
    if m % 2:
        return at(np.full(len(positions), m // 2))
    return 0.5 * (at(np.full(len(positions), m // 2 - 1)) + at(np.full(len(positions), m // 2)))


def block_medians(graph: CityGraph, heights: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Each row's median known height of the other buildings of its block (NaN: none, or in no block)."""
    out = np.full(len(rows), np.nan)
    block = graph.building_block
    known = np.flatnonzero(np.isfinite(heights) & (block >= 0))
    by_block = {}
    order = known[np.argsort(block[known], kind="stable")]
    starts = np.flatnonzero(np.r_[True, block[order][1:] != block[order][:-1]]) if len(order) else []
    for start, end in zip(starts, np.r_[starts[1:], len(order)] if len(order) else []):
        members = order[start:end]
        by_block[int(block[members[0]])] = members[np.argsort(heights[members], kind="stable")]
    for k, i in enumerate(rows):
        members = by_block.get(int(block[i]))
        if members is None:
            continue
        values = heights[members]
        own = np.flatnonzero(members == i)
        out[k] = _median_without(values, own)[0] if len(own) else np.median(values)
    return out


def adjacent_medians(graph: CityGraph, heights: np.ndarray) -> np.ndarray:
    """Per block, the median known height of the buildings of its adjacent blocks (NaN: none known)."""
    block = graph.building_block
    members = [[] for _ in range(graph.n_blocks)]
    for i in np.flatnonzero(np.isfinite(heights) & (block >= 0)):
        members[block[i]].append(heights[i])
    neighbours = [[] for _ in range(graph.n_blocks)]
    for a, b in graph.edges:
        neighbours[a].append(b)
        neighbours[b].append(a)
    out = np.full(graph.n_blocks, np.nan)
    for b in range(graph.n_blocks):
        pooled = [h for n in neighbours[b] for h in members[n]]
        if pooled:
            out[b] = np.median(pooled)
    return out


def nearest_known(context: "HeightContext", heights: np.ndarray, rows: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Each row's median of its ``NEIGHBOURS`` nearest known heights (itself left out; a median, so that one
    tower nearby does not carry it) and the distance to the nearest (NaN: none known)."""
    known = np.flatnonzero(np.isfinite(heights))
    mean, nearest_distance = np.full(len(rows), np.nan), np.full(len(rows), np.nan)
    if len(known) == 0 or len(rows) == 0:
        return mean, nearest_distance
    k = min(NEIGHBOURS + 1, len(known))
    distance, nearest = cKDTree(context.centroids[known]).query(context.centroids[rows], k=k)
    distance, nearest = distance.reshape(len(rows), k), nearest.reshape(len(rows), k)
    distance = np.where(known[nearest] == rows[:, None], np.inf, distance)
    order = np.argsort(distance, axis=1, kind="stable")[:, :NEIGHBOURS]
    distance = np.take_along_axis(distance, order, axis=1)
    values = heights[known[np.take_along_axis(nearest, order, axis=1)]]
    finite = np.isfinite(distance)
    any_known = finite.any(axis=1)
    mean[any_known] = np.nanmedian(np.where(finite, values, np.nan)[any_known], axis=1)
    nearest_distance = np.where(finite[:, 0], distance[:, 0], np.nan)
    return mean, nearest_distance


def features(graph: CityGraph, context: HeightContext, heights: np.ndarray, levels: np.ndarray,
             rows: np.ndarray) -> np.ndarray:
    """The features (len(rows), len(FEATURE_NAMES)) of buildings ``rows`` given the known ``heights``
    (NaN: unknown); a row's own height is never used."""
    known = np.isfinite(heights)
    row_block = graph.building_block[rows]
    inside = row_block >= 0
    out = np.full((len(rows), len(FEATURE_NAMES)), np.nan)
    out[:, 0:3] = context.footprint[rows]
    out[inside, 3:9] = context.block_stats[row_block[inside]]
    out[:, 9] = block_medians(graph, heights, rows)
    out[inside, 10] = adjacent_medians(graph, heights)[row_block[inside]]
    mean, distance = nearest_known(context, heights, rows)
    out[:, 11], out[:, 12] = mean, np.log1p(distance)
    out[:, 13] = float(np.median(heights[known])) if known.any() else np.nan
    out[:, 14] = levels[rows]
    return out


def _hidden_blocks(graph: CityGraph, heights: np.ndarray, rng: np.random.Generator, share: float) -> np.ndarray:
    """Heights with the known ones of a random ``share`` of the blocks with known heights set to NaN."""
    known_blocks = np.unique(graph.building_block[np.isfinite(heights) & (graph.building_block >= 0)])
    hidden = rng.choice(known_blocks, size=int(round(share * len(known_blocks))), replace=False)
    masked = heights.copy()
    masked[np.isin(graph.building_block, hidden)] = np.nan
    return masked


def nearby_medians(graph: CityGraph, heights: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Each row's median known height of the other buildings of its block, else of its adjacent blocks'
    buildings, else the city's median (the rule ``nearby median``)."""
    out = block_medians(graph, heights, rows)
    block = graph.building_block[rows]
    empty = ~np.isfinite(out) & (block >= 0)
    out[empty] = adjacent_medians(graph, heights)[block[empty]]
    return np.where(np.isfinite(out), out, float(np.nanmedian(heights)))


def fit_predict(graph: CityGraph, heights: np.ndarray, levels: np.ndarray, targets: np.ndarray,
                options: HeightOptions = HeightOptions(), context: Optional[HeightContext] = None,
                fallback: Optional[Fallback] = None) -> Tuple[np.ndarray, str]:
    """Predicted heights of buildings ``targets`` from the known ``heights`` (NaN: unknown) of the same
    city, and how; levels are a feature only where some target has them. ``VALIDATION_SHARE`` of the
    city's known blocks are held out and predicted from the rest by the city median, the nearby median and
    the regressor: ``predicted`` where the regressor beats the better of the two medians there by
    ``MIN_GAIN``, else that median (``city median`` or ``nearby median``; the nearby median where too few
    are known to hold any out). Where nothing is known, ``fallback``'s reading (``block VAE``) where it is
    given and reads every target, else ``default``."""
    known = np.flatnonzero(np.isfinite(heights))
    if len(known) == 0:
        read = fallback(np.asarray(targets)) if fallback is not None and len(targets) else None
        if read is not None and np.isfinite(read).all():
            return np.clip(read, MIN_HEIGHT_M, None), FALLBACK_SOURCE
        return np.full(len(targets), DEFAULT_HEIGHT_M), "default"
    median = float(np.median(heights[known]))
    if len(known) < MIN_KNOWN:
        return np.full(len(targets), median), CITY_MEDIAN
    context = context or HeightContext.of(graph)
    if not options.use_levels or not np.isfinite(levels[targets]).any():
        levels = np.full(len(heights), np.nan)   # a feature no target has would only mislead (docs/heights.md)
    rng = np.random.default_rng(options.seed)
    held = known[~np.isfinite(_hidden_blocks(graph, heights, rng, VALIDATION_SHARE)[known])]
    if len(held) < MIN_KNOWN:                    # too few known to hold any out
        return nearby_medians(graph, heights, targets), NEARBY_MEDIAN
    training = heights.copy()
    training[held] = np.nan
    trial = regress(graph, context, training, levels, held, options, rng)
    mae = {CITY_MEDIAN: np.abs(np.nanmedian(training) - heights[held]).mean(),
           NEARBY_MEDIAN: np.abs(nearby_medians(graph, training, held) - heights[held]).mean(),
           "predicted": np.abs(trial - heights[held]).mean()}
    rule = min((CITY_MEDIAN, NEARBY_MEDIAN), key=mae.get)
    if mae["predicted"] <= (1.0 - MIN_GAIN) * mae[rule]:
        return regress(graph, context, heights, levels, targets, options, rng), "predicted"
    if rule == CITY_MEDIAN:
        return np.full(len(targets), median), CITY_MEDIAN
    return nearby_medians(graph, heights, targets), NEARBY_MEDIAN


def regress(graph: CityGraph, context: HeightContext, heights: np.ndarray, levels: np.ndarray, targets: np.ndarray,
            options: HeightOptions, rng: np.random.Generator) -> np.ndarray:
    """The regressor fitted on the known ``heights`` (and on them again with a share of their blocks
    hidden), its predictions for ``targets``."""
    import xgboost
    known = np.flatnonzero(np.isfinite(heights))
    rows = [features(graph, context, heights, levels, known)]
    masked = _hidden_blocks(graph, heights, rng, HIDDEN_BLOCK_SHARE)
    hidden_rows = known[~np.isfinite(masked[known])]
    rows.append(features(graph, context, masked, levels, hidden_rows))
    x = np.concatenate(rows)
    y = np.concatenate([heights[known], heights[hidden_rows]])
    x = x if options.context else without_context(x)
    if len(y) > options.max_rows:
        keep = np.sort(rng.choice(len(y), size=options.max_rows, replace=False))
        x, y = x[keep], y[keep]
    model = xgboost.XGBRegressor(n_estimators=options.trees, max_depth=options.depth,
                                 learning_rate=options.learning_rate, objective="reg:absoluteerror",
                                 min_child_weight=options.min_child_weight, subsample=0.8, colsample_bytree=0.8,
                                 random_state=options.seed, n_jobs=available_cores(), tree_method="hist")
    model.fit(x, np.log(np.maximum(y, MIN_HEIGHT_M)) - np.log(context_base(x, options.base)))
    wanted = features(graph, context, heights, levels, targets)
    wanted = wanted if options.context else without_context(wanted)
    predicted = context_base(wanted, options.base) * np.exp(model.predict(wanted).astype(float))
    return np.clip(predicted, MIN_HEIGHT_M, None)


CONTEXT_FEATURES = ("block_median", "adjacent_median", "nearest_median", "log_nearest_distance")


def without_context(x: np.ndarray) -> np.ndarray:
    """``x`` with the known-heights-around features set to NaN (unknown), the city median kept."""
    x = x.copy()
    x[:, [FEATURE_NAMES.index(n) for n in CONTEXT_FEATURES]] = np.nan
    return x


def context_base(x: np.ndarray, base: str = "city") -> np.ndarray:
    """What the regressor corrects: the city median (``city``) or the nearest known heights' median
    (``nearest``; the city median where none is known). It learns the log ratio of a height to this, so
    that with little to learn from it stays near it."""
    nearest, city = x[:, FEATURE_NAMES.index("nearest_median")], x[:, FEATURE_NAMES.index("city_median")]
    chosen = np.where(np.isfinite(nearest), nearest, city) if base == "nearest" else city
    return np.maximum(chosen, MIN_HEIGHT_M)


def levels_of(graph: CityGraph) -> np.ndarray:
    """Tagged levels per building (NaN where none), from the city graph's ``levels`` column where it has
    one, else from heights that came from levels."""
    levels = getattr(graph, "levels", None)
    if levels is not None:
        return np.asarray(levels, dtype=float)
    from ..reading.osm_tags import STOREY_HEIGHT_M
    from_levels = np.array([s == "levels" for s in graph.height_sources], dtype=bool)
    return np.where(from_levels, graph.heights / STOREY_HEIGHT_M, np.nan)


def fill_missing_heights(graph: CityGraph, options: HeightOptions = HeightOptions(),
                         fallback: Optional[Fallback] = None) -> Tuple[np.ndarray, list]:
    """Every building's height and its source (``height``, ``levels``, ``predicted``, ``city median``,
    ``block VAE``, ``default``): tagged heights and levels kept, the missing ones predicted (``fallback``:
    ``fit_predict``'s)."""
    heights = np.asarray(graph.heights, dtype=float).copy()
    sources = ["levels" if s == "levels" else ("height" if np.isfinite(h) else "missing")
               for h, s in zip(heights, graph.height_sources)]
    missing = np.flatnonzero(~np.isfinite(heights))
    if len(missing):
        predicted, how = fit_predict(graph, heights, levels_of(graph), missing, options, fallback=fallback)
        heights[missing] = predicted
        for i in missing:
            sources[i] = how
    return heights, sources
