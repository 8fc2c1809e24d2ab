"""Missing heights (``engine.generation.heights``): how the method is chosen, on the demo city (Helsinki), whose
buildings carry 172 known heights (tagged or from levels)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.engine.test_completion import demo_graph  # noqa: F401 (fixture)


@pytest.fixture(scope="module")
def city(demo_graph):  # noqa: F811
    from engine.generation.heights import HeightContext
    heights = np.asarray(demo_graph.heights, dtype=float)
    return demo_graph, HeightContext.of(demo_graph), heights


def hidden(heights, rows):
    out = heights.copy()
    out[rows] = np.nan
    return out


def test_the_chosen_method_does_at_least_as_well_as_the_city_median_and_repeats_under_its_seed(city):
    """A fifth of the known heights hidden: what ``fit_predict`` chooses is no worse on them than the city
    median, and the same under a seed."""
    from engine.generation.heights import CITY_MEDIAN, NEARBY_MEDIAN, HeightOptions, fit_predict, levels_of
    graph, context, heights = city
    known = np.flatnonzero(np.isfinite(heights))
    targets = known[::5]
    masked = hidden(heights, targets)
    levels = levels_of(graph)
    levels[targets] = np.nan
    first, how = fit_predict(graph, masked, levels, targets, HeightOptions(seed=3), context)
    again, how_again = fit_predict(graph, masked, levels, targets, HeightOptions(seed=3), context)
    assert how in ("predicted", CITY_MEDIAN, NEARBY_MEDIAN) and how == how_again
    assert np.array_equal(first, again) and np.isfinite(first).all() and (first >= 2.0).all()
    error, median_error = np.abs(first - heights[targets]).mean(), np.abs(np.nanmedian(masked) - heights[targets]).mean()
    assert error <= median_error


def test_the_nearby_median_reads_the_block_then_its_neighbours_then_the_city(city):
    from engine.generation.heights import adjacent_medians, block_medians, nearby_medians
    graph, context, heights = city
    rows = np.flatnonzero(graph.building_block >= 0)
    nearby = nearby_medians(graph, heights, rows)
    own, adjacent = block_medians(graph, heights, rows), adjacent_medians(graph, heights)[graph.building_block[rows]]
    assert np.isfinite(nearby).all()
    with_own = np.isfinite(own)
    assert with_own.any() and np.array_equal(nearby[with_own], own[with_own])
    from_neighbours = ~with_own & np.isfinite(adjacent)
    assert from_neighbours.any() and np.array_equal(nearby[from_neighbours], adjacent[from_neighbours])
    neither = ~with_own & ~np.isfinite(adjacent)
    assert np.all(nearby[neither] == np.nanmedian(heights))
