"""Tidying generated footprints: inside the block, no overlaps, nothing else changed."""

import numpy as np
import pytest
from shapely.geometry import box
from shapely.ops import unary_union

from engine.codec import DecodedRings
from engine.tidy import tidy_block


def rings(*boxes):
    outers = [np.asarray(box(*b).exterior.coords)[:-1] for b in boxes]
    return DecodedRings(outers, {}, np.arange(len(boxes), dtype=float), np.arange(len(boxes)))


def test_cut_to_the_block_and_overlaps_removed():
    block = box(0, 0, 100, 50)
    decoded = rings((10, 10, 30, 30), (90, 10, 110, 30), (25, 10, 45, 30), (60, 10, 61, 13), (35, 12, 40, 28))
    shapes, kept = tidy_block(block, decoded, convex=True)
    by_index = dict(zip(kept.tolist(), shapes))
    assert by_index[0].equals(box(10, 10, 30, 30))                # inside and untouched
    assert by_index[1].area == pytest.approx(200.0)               # half outside: cut to the block, kept
    assert by_index[2].area == pytest.approx(300.0)               # overlapped a quarter by 0: gives it up
    assert 3 not in by_index                                      # 3 m2: below the smallest building kept
    assert 4 not in by_index                                      # inside building 2: nothing left, dropped
    assert all(block.contains(s) for s in shapes)
    union = unary_union(shapes)
    assert sum(s.area for s in shapes) == pytest.approx(union.area)


def test_a_concave_block_is_tested_exactly():
    block = box(0, 0, 100, 100).difference(box(40, 40, 100, 100))   # L-shaped block
    decoded = rings((30, 30, 50, 50))                                # one corner in the notch
    shapes, kept = tidy_block(block, decoded, convex=False)
    assert kept.tolist() == [0] and shapes[0].area == pytest.approx(300.0) and block.contains(shapes[0])


def test_generated_city_has_no_overlap_and_nothing_outside(tiny_models, queens_window_graph):
    from engine.evaluate import evaluate_layout
    from engine.layout import complete_city
    bvae, gmae, _, _, _ = tiny_models
    layouts = {tidy: complete_city(queens_window_graph, bvae, gmae, keep_existing=False, prior_fraction=0.0,
                                   tidy=tidy) for tidy in (False, True)}
    scores = {}
    for tidy, layout in layouts.items():
        generated = {int(b): True for b in layout.generated_blocks}
        scores[tidy] = evaluate_layout(queens_window_graph, list(zip(layout.footprints, layout.block,
                                                                     layout.height)), generated)
    assert scores[True]["overlap_pct"] < 1e-6 and scores[True]["out_block_pct"] < 1e-6
    assert len(layouts[True].footprints) <= len(layouts[False].footprints)
