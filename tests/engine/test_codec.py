"""The canonical block codec: exact round trips, hard block shapes, capacity, real blocks."""

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import LineString, Polygon, box

from engine.evaluation.codec_eval import evaluate_codec
from engine.footprints.codec import CodecConfig, F, SLOT_FEATURES, decode_block, encode_block, spread, template
from engine.footprints.medial_axis import medial_axis


def round_trip(block, buildings, heights=None, config=CodecConfig()):
    heights = np.arange(len(buildings), dtype=float) + 3.0 if heights is None else heights
    encoded = encode_block(block, buildings, heights, config)
    footprints, rec_heights, live = decode_block(encoded.frame, encoded.slots)
    return encoded, footprints, rec_heights, live


def assert_exact(buildings, encoded, footprints, heights, rec_heights, live, tol=1e-6):
    assert len(footprints) == len(buildings)
    for j, slot in enumerate(live):
        i = encoded.building_of_slot[slot]
        assert footprints[j].symmetric_difference(buildings[i]).area <= tol * max(buildings[i].area, 1.0)
        assert rec_heights[j] == pytest.approx(heights[i])


def test_templates_have_the_area_they_encode():
    for shape in range(5):
        for fill in (0.55, 0.7, 0.85, 0.97):
            polygon = Polygon(template(shape, fill))
            assert polygon.is_valid and polygon.area == pytest.approx(fill)


def test_spread_keeps_order_and_capacity():
    assert spread(np.array([0, 0, 0]), 5).tolist() == [0, 1, 2]
    assert spread(np.array([4, 4, 4]), 5).tolist() == [2, 3, 4]
    assert spread(np.array([1, 3]), 5).tolist() == [1, 3]


def test_rotated_rectangular_block_round_trip_is_exact():
    block = affinity.rotate(box(0, 0, 240, 90), 33, origin=(0, 0))
    houses = [affinity.rotate(box(10 + 14 * i, 8, 20 + 14 * i, 22), 33, origin=(0, 0)) for i in range(16)]
    houses += [affinity.rotate(box(10 + 20 * i, 60, 26 + 20 * i, 80), 33, origin=(0, 0)) for i in range(10)]
    heights = np.linspace(4, 30, len(houses))
    encoded, fp, h, live = round_trip(block, houses, heights)
    assert_exact(houses, encoded, fp, heights, h, live)
    assert encoded.slots.shape == (CodecConfig().slots, len(SLOT_FEATURES))
    rows = {int(s) // CodecConfig().cols for s in live}
    assert len(rows) == 2                        # the two house rows stay two grid rows


def test_l_shaped_and_courtyard_footprints_round_trip():
    block = box(0, 0, 200, 120)
    l_shape = Polygon([(10, 10), (50, 10), (50, 25), (25, 25), (25, 50), (10, 50)])
    courtyard = Polygon(box(80, 20, 140, 80).exterior.coords, [box(95, 35, 125, 65).exterior.coords])
    encoded, fp, h, live = round_trip(block, [l_shape, courtyard])
    shapes = sorted(int(encoded.slots[s, F["shape"]]) for s in live)
    assert shapes[-1] == 5 and 1 <= shapes[0] <= 4
    assert_exact([l_shape, courtyard], encoded, fp, np.array([3.0, 4.0]), h, live)


def test_l_shaped_block_gets_a_chord_axis_and_keeps_positions():
    block = Polygon([(0, 0), (300, 0), (300, 60), (60, 60), (60, 260), (0, 260)])
    houses = [box(10 + 25 * i, 10, 25 + 25 * i, 30) for i in range(11)] + \
             [box(10, 80 + 25 * i, 30, 95 + 25 * i) for i in range(7)]
    encoded, fp, h, live = round_trip(block, houses)
    assert len(encoded.frame.axis.points) > 2
    errors = [fp[j].centroid.distance(houses[encoded.building_of_slot[s]].centroid) for j, s in enumerate(live)]
    assert max(errors) < 0.02 * np.hypot(300, 260)


def test_curved_block_round_trip():
    arc = LineString([(100 * np.cos(a), 100 * np.sin(a)) for a in np.linspace(0, np.pi, 40)])
    block = arc.buffer(30, cap_style=2)
    houses = [affinity.rotate(box(-5, 110, 5, 120), d, origin=(0, 0)) for d in np.linspace(-80, 80, 12)]
    encoded, fp, h, live = round_trip(block, houses)
    assert len(fp) == 12
    errors = [fp[j].centroid.distance(houses[encoded.building_of_slot[s]].centroid) for j, s in enumerate(live)]
    assert np.mean(errors) < 1.0


def test_empty_and_tiny_blocks():
    encoded, fp, h, live = round_trip(box(0, 0, 30, 20), [])
    assert fp == [] and not encoded.slots[:, F["exists"]].any()
    tiny = box(0, 0, 6, 4)
    encoded, fp, h, live = round_trip(tiny, [box(1, 1, 5, 3)])
    assert fp[0].symmetric_difference(box(1, 1, 5, 3)).area < 1e-6


def test_more_buildings_than_slots_drops_the_smallest():
    config = CodecConfig(rows=2, cols=5)
    block = box(0, 0, 200, 50)
    sheds = [box(2 + 9 * i, 2, 4 + 9 * i, 4) for i in range(6)]          # 4 m2 each
    houses = [box(2 + 15 * i, 20, 12 + 15 * i, 30) for i in range(8)]     # 100 m2 each
    encoded, fp, h, live = round_trip(block, sheds + houses, config=config)
    assert len(fp) == 10 and len(encoded.dropped) == 4
    assert all(i < 6 for i in encoded.dropped)                              # only sheds lost


def test_long_row_spills_into_free_rows_instead_of_dropping():
    config = CodecConfig(rows=4, cols=10)
    block = box(0, 0, 400, 60)
    row = [box(2 + 13 * i, 5, 12 + 13 * i, 15) for i in range(30)]         # one row of 30 on a 10-wide grid
    encoded, fp, h, live = round_trip(block, row, config=config)
    assert len(encoded.dropped) == 0 and len(fp) == 30


def test_medial_axis_of_a_rectangle_is_straight():
    axis = medial_axis(box(-50, -10, 50, 10), 100.0, 20.0)
    assert axis.points.tolist() == [[-50.0, 0.0], [50.0, 0.0]] and axis.width == 20.0


def test_codec_on_real_queens_blocks(queens_window_graph):
    result = evaluate_codec(queens_window_graph)
    assert result["n_blocks"] == int((queens_window_graph.n_buildings_per_block > 0).sum())
    assert result["buildings_dropped_pct"] < 1.0
    assert result["pos_err_pct"] <= 1.0 and result["geom_err_pct"] <= 1.0
    assert result["count_err_pct"] <= 1.0 and result["coverage_err_pct"] <= 3.0
    assert result["overlap_pct"] <= 1.0 and result["out_block_pct"] <= 1.0


def test_codec_is_deterministic(helsinki_graph):
    a, b = evaluate_codec(helsinki_graph), evaluate_codec(helsinki_graph)
    assert a == b


def test_batched_templates_equal_the_single_ones():
    from engine.footprints.codec import templates
    rng = np.random.default_rng(0)
    shapes, fills = rng.integers(0, 6, 300), rng.uniform(0.0, 1.1, 300)
    seen = set()
    for index, outlines in templates(shapes, fills):
        for j, outline in zip(index, outlines):
            np.testing.assert_allclose(outline, template(int(shapes[j]), fills[j]), atol=1e-12)
            seen.add(int(j))
    assert seen == set(range(300))


def overlap_area(footprints):
    from shapely.ops import unary_union
    return sum(f.area for f in footprints) - unary_union(footprints).area


def test_separating_row_neighbours_removes_their_overlap_and_keeps_sizes(queens_window_graph):
    """Real Queens blocks with every footprint made 15 % wider along its row (a decoder's typical error):
    moving row neighbours apart removes most of the overlap it causes and keeps every footprint's area; the
    real layouts (which do not overlap) move little."""
    from engine.footprints.codec import decode_block_rings
    g = queens_window_graph
    occupied = [b for b in np.flatnonzero(g.n_buildings_per_block >= 8)][:25]
    overlap_before = overlap_after = 0.0
    shifts = []
    for b in occupied:
        members = g.buildings_of(b)
        encoded = encode_block(g.blocks[b], [g.buildings[i] for i in members], g.heights[members])
        real = decode_block_rings(encoded.frame, encoded.slots).polygons()
        kept = decode_block_rings(encoded.frame, encoded.slots, 40).polygons()
        assert sum(abs(p.area - q.area) for p, q in zip(real, kept)) < 1e-6 * sum(p.area for p in real)
        shifts += [p.centroid.distance(q.centroid) for p, q in zip(real, kept)]
        wide = encoded.slots.copy()
        wide[:, F["size_x"]] *= 1.15
        plain = decode_block_rings(encoded.frame, wide).polygons()
        moved = decode_block_rings(encoded.frame, wide, 40).polygons()
        assert [round(p.area, 6) for p in plain] == [round(q.area, 6) for q in moved]
        overlap_before += overlap_area(plain)
        overlap_after += overlap_area(moved)
    assert overlap_before > 100.0 and overlap_after < 0.25 * overlap_before
    assert np.mean(shifts) < 0.5 and np.median(shifts) < 1e-6


def test_row_gaps_are_where_rotated_rectangles_overlap():
    """``row_gaps``' interval against GEOS: rectangles of random sizes and angles (a quarter of them square to
    the axis, as most decoded buildings are: a side normal across the axis), the second moved along the axis
    across a range of distances, overlap (by more than a speck) exactly inside the interval."""
    from shapely import affinity
    from shapely.geometry import box
    from engine.footprints.codec import row_gaps
    rng = np.random.default_rng(3)
    n = 200
    first = np.column_stack([rng.uniform(4, 30, n), rng.uniform(4, 30, n), rng.uniform(-np.pi / 4, np.pi / 4, n)])
    second = np.column_stack([rng.uniform(4, 30, n), rng.uniform(4, 30, n), rng.uniform(-np.pi / 4, np.pi / 4, n)])
    first[:50, 2] = second[:50, 2] = 0.0
    offset = rng.uniform(-35, 35, n)
    low, high = row_gaps(first, second, offset)

    def rectangle(r, x, y):
        turned = affinity.rotate(box(-r[0] / 2, -r[1] / 2, r[0] / 2, r[1] / 2), r[2], origin=(0, 0), use_radians=True)
        return affinity.translate(turned, x, y)

    passing = 0
    for k in range(n):
        a = rectangle(first[k], 0.0, 0.0)
        passing += bool(low[k] >= high[k])
        for d in np.linspace(-60.0, 60.0, 97):
            if min(abs(d - low[k]), abs(d - high[k])) < 0.1:
                continue                                  # corners touching: GEOS' area is a speck either way
            overlaps = a.intersection(rectangle(second[k], d, offset[k])).area > 1e-6
            assert overlaps == bool(low[k] < d < high[k]), (k, d, low[k], high[k])
    assert 0 < passing < n


def test_turned_row_neighbours_are_moved_apart_until_they_no_longer_overlap():
    """``separate_row_neighbours`` on rectangles turned towards the axis' normal (where a gap from the sides'
    cosine shares is too short): after the move no two of the row overlap, and a pair whose offsets keep it
    apart is left where it was."""
    from shapely import affinity
    from shapely.geometry import box
    from engine.footprints.codec import separate_row_neighbours
    rectangles = np.array([[10.0, 20.0, 0.7], [10.0, 20.0, -0.6], [12.0, 18.0, 0.75], [8.0, 8.0, 0.0], [8.0, 8.0, 0.0]])
    s = np.array([0.0, 8.0, 14.0, 100.0, 103.0])
    t = np.array([0.0, 1.0, -1.0, 0.0, 30.0])            # the last two pass each other across the axis
    moved = separate_row_neighbours(s, t, rectangles, np.zeros(5, dtype=int))

    def rectangle(r, x, y):
        return affinity.translate(affinity.rotate(box(-r[0] / 2, -r[1] / 2, r[0] / 2, r[1] / 2), r[2],
                                                  origin=(0, 0), use_radians=True), x, y)

    before = [rectangle(r, x, y) for r, x, y in zip(rectangles, s, t)]
    after = [rectangle(r, x, y) for r, x, y in zip(rectangles, moved, t)]
    assert before[0].intersection(before[1]).area > 10.0
    assert all(a.intersection(b).area < 1e-6 for k, a in enumerate(after) for b in after[k + 1:])
    assert moved[3:].tolist() == s[3:].tolist() and np.all(np.diff(moved[:3]) > 0)


def test_isotonic_fit_is_the_nearest_non_decreasing_sequence():
    from engine.footprints.codec import isotonic
    assert isotonic(np.array([1.0, 3.0, 2.0, 4.0])).tolist() == [1.0, 2.5, 2.5, 4.0]
    assert isotonic(np.array([3.0, 2.0, 1.0])).tolist() == [2.0, 2.0, 2.0]
    y = np.random.default_rng(0).normal(size=30)
    fit = isotonic(y)
    assert np.all(np.diff(fit) >= 0) and fit.sum() == pytest.approx(y.sum())
