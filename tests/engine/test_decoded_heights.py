"""The block VAE's reading of heights in a city where none is known (``engine.generation.decoded_heights``), on the demo
city (Helsinki) with the shipped block VAE: every building gets a finite height that follows its footprint,
closer to the real heights than the flat default, and the reading is used only where nothing is known."""

from __future__ import annotations

import dataclasses
from functools import partial

import numpy as np
import pytest

from tests.engine.test_completion import demo_graph, shipped  # noqa: F401 (fixtures)


@pytest.fixture(scope="module")
def unknown_city(demo_graph):  # noqa: F811
    """The demo city with every height and level hidden, and its real heights."""
    real = np.asarray(demo_graph.heights, dtype=float)
    hidden = dataclasses.replace(demo_graph, heights=np.full(len(real), np.nan),
                                 height_sources=["missing"] * len(real))
    if hasattr(hidden, "levels") and hidden.levels is not None:
        hidden = dataclasses.replace(hidden, levels=np.full(len(real), np.nan))
    return hidden, real


def test_a_city_without_heights_gets_the_block_vae_reading_for_every_building(unknown_city, shipped):  # noqa: F811
    from engine.generation.decoded_heights import HEIGHT_RANGE_M, decoded_heights
    from engine.generation.heights import DEFAULT_HEIGHT_M, FALLBACK_SOURCE, fill_missing_heights
    graph, real = unknown_city
    heights, how = fill_missing_heights(graph, fallback=partial(decoded_heights, graph, shipped[0]))
    assert set(how) == {FALLBACK_SOURCE}
    assert np.isfinite(heights).all() and (heights >= 2.0).all() and (heights <= HEIGHT_RANGE_M[1]).all()
    assert len(np.unique(np.round(heights, 1))) > 20                 # it follows the buildings, not one value
    outside = graph.building_block < 0
    assert outside.any()                                              # the demo has buildings in no block
    assert np.allclose(heights[outside], heights[outside][0])         # those get the city's one median
    known = np.isfinite(real)
    assert np.abs(heights[known] - real[known]).mean() < np.abs(DEFAULT_HEIGHT_M - real[known]).mean()
    again, _ = fill_missing_heights(graph, fallback=partial(decoded_heights, graph, shipped[0]))
    assert np.array_equal(heights, again)


def test_the_reading_is_not_used_where_some_height_is_known(demo_graph, shipped):  # noqa: F811
    from engine.generation.decoded_heights import decoded_heights
    from engine.generation.heights import FALLBACK_SOURCE, fill_missing_heights
    calls = []

    def reading(targets):
        calls.append(len(targets))
        return decoded_heights(demo_graph, shipped[0], targets)

    heights, how = fill_missing_heights(demo_graph, fallback=reading)
    assert not calls and FALLBACK_SOURCE not in how and np.isfinite(heights).all()


def test_without_the_reading_a_city_without_heights_gets_the_default(unknown_city):
    from engine.generation.heights import DEFAULT_HEIGHT_M, fill_missing_heights
    graph, _ = unknown_city
    heights, how = fill_missing_heights(graph)
    assert set(how) == {"default"} and np.all(heights == DEFAULT_HEIGHT_M)
