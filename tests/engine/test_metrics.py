"""Reconstruction metrics on cases with known answers."""

import numpy as np
import pytest
from shapely.geometry import box

from engine.evaluation.metrics import ReconstructionMetrics

BLOCK = box(0, 0, 100, 50)          # diagonal 111.8 m, long side 100 m


def measure(real, rec, real_h=None, rec_h=None, matches=None):
    m = ReconstructionMetrics()
    real_h = np.full(len(real), 5.0) if real_h is None else np.asarray(real_h, float)
    rec_h = np.full(len(rec), 5.0) if rec_h is None else np.asarray(rec_h, float)
    if matches is None:
        matches = np.array([[i, i] for i in range(min(len(real), len(rec)))]).reshape(-1, 2)
    m.add_block(BLOCK, real, real_h, rec, rec_h, matches)
    return m.result()


def test_identical_layouts_score_zero():
    layout = [box(5, 5, 15, 15), box(30, 5, 45, 20)]
    result = measure(layout, layout)
    for key in ("overlap_pct", "out_block_pct", "pos_err_pct", "geom_err_pct", "count_err_pct", "coverage_err_pct"):
        assert result[key] == 0.0


def test_shifted_building_position_error():
    result = measure([box(10, 10, 20, 20)], [box(13, 14, 23, 24)])      # moved by 5 m
    assert result["pos_err_pct"] == pytest.approx(100 * 5 / np.hypot(100, 50))
    assert result["geom_err_pct"] == pytest.approx(0.0, abs=1e-9)


def test_geometry_error_counts_length_width_height():
    result = measure([box(10, 10, 20, 20)], [box(10, 10, 22, 20)], real_h=[5.0], rec_h=[8.0])
    assert result["geom_err_pct"] == pytest.approx(100 * (2 + 0 + 3) / 3 / 100)


def test_overlap_and_out_of_block():
    result = measure([box(0, 0, 1, 1)] * 2, [box(10, 10, 20, 20), box(15, 10, 25, 20)])
    assert result["overlap_pct"] == pytest.approx(100 * 50 / 200)
    outside = measure([box(90, 10, 100, 20)], [box(95, 10, 105, 20)])
    assert outside["out_block_pct"] == pytest.approx(50.0)


def test_count_and_coverage_errors():
    result = measure([box(5, 5, 15, 15), box(30, 5, 40, 15)], [box(5, 5, 15, 15)])
    assert result["count_err_pct"] == pytest.approx(50.0)
    assert result["coverage_err_pct"] == pytest.approx(50.0)
