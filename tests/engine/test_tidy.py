"""Tidying generated footprints: inside the block, no overlaps, nothing else changed."""

import numpy as np
import pytest
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from engine.footprints.codec import DecodedRings
from engine.footprints.tidy import despiked, distinct_vertices, spike_tips, spiked, tidy_block


def rings(*boxes):
    outers = [np.asarray(box(*b).exterior.coords)[:-1] for b in boxes]
    return DecodedRings(outers, {}, np.arange(len(boxes), dtype=float), np.arange(len(boxes)))


def test_moved_inside_or_cut_to_the_block_and_overlaps_removed():
    block = box(0, 0, 100, 50)
    decoded = rings((10, 10, 30, 30), (90, 10, 110, 30), (25, 10, 45, 30), (60, 10, 61, 13), (35, 12, 40, 28),
                    (-20, 38, 120, 46))
    shapes, kept = tidy_block(block, decoded, convex=True)
    by_index = dict(zip(kept.tolist(), shapes))
    assert by_index[0].equals(box(10, 10, 30, 30))                # inside and untouched
    moved = by_index[1]                                           # half outside: moved inside whole
    assert moved.area == pytest.approx(400.0) and 99.9 < moved.bounds[2] < 100.0
    assert by_index[2].area == pytest.approx(300.0)               # overlapped a quarter by 0: gives it up
    assert 3 not in by_index                                      # 3 m2: below the smallest building kept
    assert 4 not in by_index                                      # inside building 2: nothing left, dropped
    assert by_index[5].area == pytest.approx(800.0)               # longer than the block: cut to it
    assert all(block.contains(s) for s in shapes)
    union = unary_union(shapes)
    assert sum(s.area for s in shapes) == pytest.approx(union.area)


def test_a_concave_block_is_tested_exactly():
    block = box(0, 0, 100, 100).difference(box(40, 40, 100, 100))   # L-shaped block
    corner = rings((30, 30, 50, 50))                                 # one corner in the notch: moved out of it
    shapes, kept = tidy_block(block, corner, convex=False)
    assert kept.tolist() == [0] and shapes[0].area == pytest.approx(400.0) and block.contains(shapes[0])
    triangle = np.array([(30.0, 30.0), (90.0, 30.0), (30.0, 90.0)])  # every vertex inside, an edge across
    shapes, kept = tidy_block(block, DecodedRings([triangle], {}, np.zeros(1), np.zeros(1, int)), convex=False)
    assert kept.tolist() == [0] and block.contains(shapes[0]) and shapes[0].area < 1800.0 - 100.0


def test_footprints_out_of_the_boundarys_reach_are_decided_without_geos(monkeypatch):
    """``beyond_reach`` on an L-shaped block: true only where no boundary segment comes near a footprint
    (a hole's too); in tidying a footprint far outside is dropped and one far inside kept whole without GEOS,
    while one whose vertices all lie outside but which crosses an arm of the block is still cut by GEOS."""
    from engine.footprints import tidy
    from engine.footprints.tidy import beyond_reach, boundary_segments
    block = box(0, 0, 100, 100).difference(box(40, 40, 100, 100))
    far_inside, across, near_outside, far_outside, crossing = rings(
        (5, 5, 15, 15), (30, 30, 50, 50), (40.5, 45, 50.5, 55), (150, 150, 160, 160), (-10, 60, 50, 70)).outers
    reach = beyond_reach([far_inside, across, near_outside, far_outside, crossing], boundary_segments(block))
    assert reach.tolist() == [True, False, False, True, False]
    holed = box(0, 0, 100, 100).difference(box(45, 45, 55, 55))          # a hole inside the footprint's disc
    assert beyond_reach(rings((40, 40, 60, 60)).outers, boundary_segments(holed)).tolist() == [False]
    operations = []
    overlay = tidy.overlay
    monkeypatch.setattr(tidy, "overlay", lambda shape, operation, other: (
        operations.append(operation), overlay(shape, operation, other))[1])
    decoded = rings((5, 5, 15, 15), (150, 150, 160, 160), (-10, 60, 50, 70))
    shapes, kept = tidy_block(block, decoded, convex=False)
    assert kept.tolist() == [0, 2] and shapes[0].equals(box(5, 5, 15, 15))
    assert shapes[1].area == pytest.approx(400.0)                     # the arm's part of the crossing one
    assert operations == ["intersection"]                             # GEOS cut only the crossing one


def test_shifts_inside_move_each_footprint_as_little_as_it_needs():
    from engine.footprints.tidy import INSIDE_MARGIN, shifts_inside
    block = box(0, 0, 100, 50)
    ring = np.asarray(box(95, 45, 105, 55).exterior.coords)[:-1]     # over a corner
    corner = 5.0 + INSIDE_MARGIN / np.sqrt(2.0)                       # to the corner and the margin past it
    assert shifts_inside(block, [ring], [20.0])[0] == pytest.approx([-corner, -corner], abs=1e-6)
    assert shifts_inside(block, [ring], [5.0]) == [None]              # further than allowed
    wide = np.asarray(box(-10, 10, 120, 20).exterior.coords)[:-1]     # cannot fit
    left = np.asarray(box(-3, 10, 7, 20).exterior.coords)[:-1]        # 3 m over the left edge
    inside = np.asarray(box(40, 10, 50, 20).exterior.coords)[:-1]
    together = shifts_inside(block, [ring, wide, left, inside], [20.0, 200.0, 20.0, 20.0])
    alone = [shifts_inside(block, [r], [limit])[0] for r, limit in ((ring, 20.0), (wide, 200.0), (left, 20.0),
                                                                      (inside, 20.0))]
    assert together[1] is None and alone[1] is None
    assert together[2] == pytest.approx([3.0 + INSIDE_MARGIN, 0.0], abs=1e-6) and together[3].tolist() == [0, 0]
    for a, b in zip(together, alone):                                # tested together, each as alone
        assert (a is None and b is None) or np.array_equal(a, b)


def test_generated_city_has_no_overlap_and_nothing_outside(tiny_models, helsinki_graph):
    from engine.evaluation.evaluate import evaluate_layout
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    bvae, gmae, _, _, _ = tiny_models
    layouts = {tidy: complete_city(helsinki_graph, bvae, gmae,
                                   GenerationOptions(keep_existing=False, prior_fraction=0.0,
                                                     tidy=tidy)) for tidy in (False,
                                   True)}
    scores = {}
    for tidy, layout in layouts.items():
        generated = {int(b): True for b in layout.generated_blocks}
        scores[tidy] = evaluate_layout(helsinki_graph, list(zip(layout.footprints, layout.block,
                                                                     layout.height)), generated)
    assert scores[True]["overlap_pct"] < 1e-6 and scores[True]["out_block_pct"] < 1e-6
    assert len(layouts[True].footprints) <= len(layouts[False].footprints)
    outlines = [distinct_vertices(np.asarray(g.exterior.coords)[:, :2]) for g in layouts[True].footprints]
    assert not any(spike_tips(r).any() for r in outlines)          # no needles left by the cuts


@pytest.mark.parametrize("tip", [[(14, 5)], [(14, 5), (14, 5)]])
def test_a_spike_is_cut_off_and_nothing_else(tip):
    needle = Polygon([(0, 0), (10, 0), (10, 5), *tip, (10, 5.0001), (10, 10), (0, 10)])
    assert needle.is_valid and needle.bounds[2] == 14
    cleaned = despiked(needle)
    assert cleaned.is_valid and cleaned.bounds == (0, 0, 10, 10)
    assert cleaned.symmetric_difference(box(0, 0, 10, 10)).area < 1e-3
    square = box(0, 0, 10, 10)
    assert despiked(square) is square                               # nothing to cut: the same object
    polygons = [needle, square, square.difference(box(2, 2, 4, 4))]
    rings = [[np.asarray(r.coords) for r in [p.exterior, *p.interiors]] for p in polygons]
    assert spiked(rings).tolist() == [True, False, False]


def test_a_wedge_with_area_is_kept():
    wedge = Polygon([(0, 0), (10, 0), (10, 5), (30, 5), (10, 5.6), (10, 10), (0, 10)])   # 6 m2 of 106
    assert spike_tips(np.asarray(wedge.exterior.coords)).any()
    assert despiked(wedge) is wedge


def test_separating_axes_rule_out_only_footprints_that_cannot_meet():
    from engine.footprints.tidy import separated
    square = np.asarray(box(0, 0, 10, 10).exterior.coords)[:-1]
    def moved(dx, dy):
        return square + (dx, dy)
    diamond = np.array([(5.0, 0.0), (0.0, 5.0), (-5.0, 0.0), (0.0, -5.0)])
    tilted_gap = diamond + (7.0, 7.0)                 # bounding boxes overlap, the diamonds do not
    ell = np.array([(0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)], dtype=float)   # an L
    in_notch = np.array([(6, 6), (9, 6), (9, 9), (6, 9)], dtype=float)
    outers = [square, moved(20, 0), moved(10, 0), moved(5, 5), diamond, tilted_gap, ell, in_notch]
    pairs = np.array([(0, 1), (0, 2), (0, 3), (4, 5), (6, 7)])
    # apart / touching (GEOS decides) / overlapping / a gap only a tilted axis shows / inside the L's hull
    assert separated(outers, pairs).tolist() == [True, False, False, True, False]


def test_areas_match_geos_on_world_coordinates():
    from shapely.geometry import Polygon
    from engine.footprints.tidy import ring_areas
    rng = np.random.default_rng(3)
    outers = [np.array([(605000.0, 4506000.0)]) + box(0, 0, *rng.uniform(1, 30, 2)).exterior.coords[:-1]
              + rng.uniform(0, 500, 2) for _ in range(20)]
    hole = outers[0].mean(0) + (outers[0] - outers[0].mean(0)) * 0.4
    decoded = DecodedRings(outers, {0: [hole]}, np.zeros(20), np.arange(20))
    expected = [Polygon(o, decoded.holes.get(j, [])).area for j, o in enumerate(outers)]
    assert np.allclose(ring_areas(decoded), expected, rtol=1e-12, atol=1e-9)
