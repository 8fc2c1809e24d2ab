"""Generated heights calibrated to a city's known heights, or set around a typical height the user gives
(``engine.generation.height_calibration``), on the demo city (Helsinki) with the shipped models, half of its
occupied blocks kept."""

from __future__ import annotations

import numpy as np
import pytest

from tests.engine.test_completion import demo_graph, shipped  # noqa: F401 (fixtures)


def block_means(layout, heights):
    out = {}
    for h, b, o in zip(heights, layout.block, layout.origin):
        if o < 0:
            out.setdefault(int(b), []).append(h)
    return {b: float(np.mean(v)) for b, v in out.items()}


@pytest.fixture(scope="module")
def layouts(demo_graph, shipped):  # noqa: F811
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    bvae, gmae = shipped
    return [complete_city(demo_graph, bvae, gmae,
                          GenerationOptions(keep_existing=False, prior_fraction=0.5, seed=1,
                                            calibrate_heights=calibrate)) for calibrate in (True,
                          False)]


def test_generated_heights_follow_the_known_heights_around_them(demo_graph, layouts):  # noqa: F811
    from engine.generation.height_calibration import CALIBRATED
    calibrated, raw = layouts
    generated = [k for k, o in enumerate(calibrated.origin) if o < 0]
    assert generated and all(calibrated.height_source[k] == CALIBRATED for k in generated)
    assert all(raw.height_source[k] == "generated" for k in generated)
    assert calibrated.footprints.wkb(generated[0]) == raw.footprints.wkb(generated[0])   # only heights change
    # scored as the study scores: each generated block's mean height against its real buildings' mean
    real = {}
    for b in block_means(raw, raw.height):
        members = demo_graph.buildings_of(b)
        values = np.asarray(demo_graph.heights, float)[members]
        if np.isfinite(values).any():
            real[b] = float(np.nanmean(values))
    assert len(real) >= 10
    errors = [np.mean([abs(block_means(layout, layout.height)[b] - v) for b, v in real.items()])
              for layout in (calibrated, raw)]
    assert errors[0] < errors[1]
    new = np.array([calibrated.height[k] for k in generated])
    assert np.isfinite(new).all() and len(np.unique(np.round(new, 2))) > 20        # the model's variation kept


def test_too_few_known_heights_leave_the_block_vae_heights(layouts):
    from engine.generation.heights import MIN_KNOWN
    from engine.generation.height_calibration import REAL_SOURCES, calibrate_layout_heights
    _, raw = layouts
    heights, sources = list(raw.height), list(raw.height_source)
    real = [k for k, (o, s) in enumerate(zip(raw.origin, sources)) if o >= 0 and s in REAL_SOURCES]
    for k in real[MIN_KNOWN - 1:]:
        sources[k] = "missing"                   # as though only MIN_KNOWN - 1 were known
    assert calibrate_layout_heights(raw.footprints, heights, sources, raw.origin) == 0
    assert heights == list(raw.height)


def test_a_typical_height_is_the_generated_median_and_keeps_the_models_variation(layouts, demo_graph,
                                                                               shipped):  # noqa: F811
    from engine.generation.height_calibration import TYPICAL, leveled_heights
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    _, raw = layouts
    bvae, gmae = shipped
    typical = complete_city(demo_graph, bvae, gmae, GenerationOptions(keep_existing=False, prior_fraction=0.5, seed=1,
                                                                      typical_height=21.0))
    generated = [k for k, o in enumerate(raw.origin) if o < 0]
    kept = [k for k, o in enumerate(raw.origin) if o >= 0]
    assert generated and all(typical.height_source[k] == TYPICAL for k in generated)
    np.testing.assert_array_equal([typical.height[k] for k in kept], [raw.height[k] for k in kept])   # kept: untouched
    assert [typical.height_source[k] for k in kept] == [raw.height_source[k] for k in kept]
    model = np.array([raw.height[k] for k in generated])
    new = np.array([typical.height[k] for k in generated])
    assert np.median(new) == pytest.approx(21.0, rel=1e-6)       # the level, though Helsinki's known heights differ
    # the block VAE's heights scaled: every ratio between two generated buildings kept
    np.testing.assert_allclose(new / model, 21.0 / np.median(model), rtol=1e-9)
    assert leveled_heights(np.array([4.0, 9.0, 16.0]), 10.0, 0.5) == pytest.approx([10 * (4 / 9) ** 0.5, 10.0,
                                                                                    10 * (16 / 9) ** 0.5])


def test_each_variant_has_the_typical_height_as_its_median_within_bounds(demo_graph, shipped):  # noqa: F811
    from engine.generation.height_calibration import TALLEST_M, TYPICAL
    from engine.generation.heights import MIN_HEIGHT_M
    from engine.generation.layout_run import run_layouts
    from engine.generation.options import GenerationOptions
    bvae, gmae = shipped
    for typical in (2.5, 140.0):                     # near the range's ends: clipped, the median kept
        run = run_layouts(demo_graph, bvae, gmae, GenerationOptions(keep_existing=False, prior_fraction=0.0,
                                                                    typical_height=typical, variants=2,
                                                                    fill_kept_heights=False))
        for layout in run.layouts:
            made = np.array([h for h, s in zip(layout.height, layout.height_source) if s == TYPICAL])
            assert len(made) == len(layout.height) > 100
            assert np.median(made) == pytest.approx(typical, rel=1e-9)
            assert made.min() >= MIN_HEIGHT_M and made.max() <= TALLEST_M
        assert run.layouts[0].height != run.layouts[1].height            # two variants, each its own
