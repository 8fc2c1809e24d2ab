"""Generation metrics on cases with known answers, and on a real city scored against itself."""

import numpy as np
import pytest
from shapely.geometry import box

from engine.evaluation.evaluate import block_layout, evaluate_layout, layout_sim

BLOCK = box(0, 0, 100, 50)


def layout(boxes, heights=None):
    return block_layout(BLOCK, boxes, np.full(len(boxes), 6.0) if heights is None else np.asarray(heights))


def test_layout_sim_known_answers():
    houses = [box(5, 5, 15, 15), box(30, 5, 45, 20), box(60, 30, 70, 45)]
    assert layout_sim(layout(houses), layout(houses)) == pytest.approx(1.0)
    assert layout_sim(layout([]), layout([])) == 1.0
    assert layout_sim(layout(houses), layout([])) == 0.0
    far = [box(80, 35, 90, 45)]
    assert layout_sim(layout([box(5, 5, 15, 15)]), layout(far)) < 0.7
    shifted = [box(6, 5, 16, 15), box(31, 5, 46, 20), box(61, 30, 71, 45)]
    assert layout_sim(layout(houses), layout(shifted)) > layout_sim(layout(houses), layout(far))
    half = layout_sim(layout(houses), layout(houses[:1]))
    assert 0.0 < half < 1.0


def test_real_city_scored_against_itself(queens_window_graph):
    g = queens_window_graph
    buildings = [(g.buildings[i], int(g.building_block[i]), float(g.heights[i]))
                 for i in np.flatnonzero(g.building_block >= 0)]
    generated = {b: True for b in range(g.n_blocks)}
    result = evaluate_layout(g, buildings, generated)
    assert result["cts"] == pytest.approx(0.0) and result["wd_5d"] == pytest.approx(0.0, abs=1e-12)
    assert result["wd_co"] == 0.0 and result["n_blocks_scored"] == int(g.known.sum())
    assert 0.0 < result["ct_real"] < 1.0
    # an empty layout: over-diverse against the real neighbours, all counts wrong
    empty = evaluate_layout(g, [], generated)
    assert empty["wd_co"] > 10 and empty["ct_gen"] != empty["ct_real"]
