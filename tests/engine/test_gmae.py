"""GMAE: mask ratios, the schedule, community batches, a tiny training run and scheduled generation."""

import math

import numpy as np
import pytest
import torch

from engine.generation.generate import accepted_counts, accepted_share, predict, scheduled_generation
from engine.models.gmae import GMAE, GMAEConfig, mask_ratio


def test_mask_ratio_is_truncated_normal():
    rng = np.random.default_rng(0)
    r = np.array([mask_ratio(rng) for _ in range(4000)])
    assert r.min() >= 0.5 and r.max() <= 1.0
    assert 0.65 < r.mean() < 0.72          # N(0.55, 0.25) cut to [0.5, 1] has mean ~0.69


@pytest.mark.parametrize("schedule", ["cosine", "linear", "log"])
def test_schedules_accept_everything_at_the_last_step(schedule):
    assert accepted_share(12, 12, schedule) == pytest.approx(1.0)
    counts = accepted_counts(100, 12, schedule)
    assert counts[-1] == 100 and np.all(np.diff(counts) >= 1)
    if schedule == "cosine":                 # few early, many late: the most confident go first
        assert counts[0] < 100 / 12 and counts[5] < 50


def test_cosine_share_matches_the_formula():
    assert accepted_share(6, 12) == pytest.approx(1 - math.cos(math.pi / 4))


def tiny_city(n=30, dims=4, levels=5, seed=0):
    rng = np.random.default_rng(seed)
    xy = np.column_stack([np.arange(n) % 6 * 120.0, np.arange(n) // 6 * 120.0])
    edges = [(i, i + 1) for i in range(n - 1) if (i + 1) % 6] + [(i, i + 6) for i in range(n - 6)]
    q = rng.integers(0, levels, size=(n, dims))
    s = rng.normal(size=(n, 4)).astype(np.float32)
    return q, s, xy, edges


def test_generation_keeps_priors_and_fills_every_block():
    q, s, xy, edges = tiny_city()
    centres = torch.linspace(-1, 1, 5).repeat(4, 1)
    model = GMAE(GMAEConfig(dims=4, levels=5, hidden=16, heads=2, depth=2), centres)
    prior = np.zeros(len(q), dtype=bool)
    prior[::3] = True
    out = scheduled_generation(model, q, prior, ~prior, s, edges, xy, steps=12, seed=1)
    assert np.array_equal(out.q[prior], q[prior]) and np.all(out.step[prior] == 0)
    assert np.all(out.step[~prior] >= 1) and np.all(out.step[~prior] <= 12)
    again = scheduled_generation(model, q, prior, ~prior, s, edges, xy, steps=12, seed=1)
    assert np.array_equal(out.q, again.q)                   # deterministic under a seed
    one = scheduled_generation(model, q, prior, ~prior, s, edges, xy, steps=1, seed=1)
    assert np.all(one.step[~prior] == 1)


def test_city_codes_and_communities(tiny_models, helsinki_graph):
    from engine.models.gmae_batches import batch_of_communities
    bvae, _, codes, _, _ = tiny_models
    assert codes.q.shape == (helsinki_graph.n_blocks, 8)
    assert np.all(codes.q[codes.has_code] >= 0) and np.all(codes.q[~codes.has_code] == -1)
    batch = batch_of_communities([codes], np.random.default_rng(0), 3, 500.0)
    assert batch["targets"].any() and torch.all(batch["masked"][batch["targets"]])
    no_code = torch.from_numpy(batch["q"].numpy()[:, 0] < 0)
    assert torch.all(batch["masked"][no_code]) and not torch.any(batch["targets"][no_code])


def test_fixed_inputs_computed_once_give_the_same_features(tiny_models):
    """Scheduled generation computes the embedded shapes and the distance bias once for all its steps: the
    context features are bit for bit those of computing them at every call."""
    from engine.models.graph_layers import TableNeighbours
    from engine.models.gmae_model import graph_tensors
    _, gmae, codes, _, _ = tiny_models
    masked = np.random.default_rng(3).random(len(codes.q)) < 0.6
    base = graph_tensors(codes.q, masked | ~codes.has_code, codes.s, [tuple(e) for e in codes.edges], codes.centroids)
    graph = TableNeighbours(base["table"], base["mask"])
    gmae.train(False)
    with torch.inference_mode():
        fixed = gmae.fixed_inputs(base["s"], graph, base["distance"])
        inputs = (base["q"], base["masked"], base["s"], graph, base["distance"])
        assert torch.equal(gmae.encode(*inputs), gmae.encode(*inputs, fixed))
        assert fixed.distance_bias.abs().sum() > 0 and fixed.shape.shape == (len(codes.q), gmae.config.hidden)


def test_drawing_codes_in_chunks_gives_the_same_codes():
    q, s, xy, edges = tiny_city()
    model = GMAE(GMAEConfig(dims=4, levels=5, hidden=16, heads=2, depth=2), torch.linspace(-1, 1, 5).repeat(4, 1))
    features = torch.randn(len(q), 16, generator=torch.Generator().manual_seed(0))
    blocks = np.arange(3, 30)
    whole = predict(model, features, blocks, 1.0, torch.Generator().manual_seed(5), chunk=1000)
    parts = predict(model, features, blocks, 1.0, torch.Generator().manual_seed(5), chunk=4)
    assert np.array_equal(whole.codes, parts.codes) and np.allclose(whole.score, parts.score)
    assert whole.codes.shape == (27, 4) and whole.codes.min() >= 0 and whole.codes.max() < 5
    # the score is the mean log-probability of the drawn bins under the model's softmax
    with torch.inference_mode():
        logp = torch.log_softmax(model.logits(features[torch.from_numpy(blocks)]), -1).numpy()
    expected = np.take_along_axis(logp, whole.codes[..., None], 2)[..., 0].mean(1)
    assert np.allclose(whole.score, expected, atol=1e-5)


def test_level_major_logits_are_the_logits_reordered():
    model = GMAE(GMAEConfig(dims=6, levels=5, hidden=16, heads=2, depth=1), torch.linspace(-1, 1, 5).repeat(6, 1))
    features = torch.randn(9, 16, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        assert torch.allclose(model.logits_by_level(features), model.logits(features).transpose(1, 2), atol=1e-6)


def test_decoding_in_chunks_gives_the_same_layout(monkeypatch, tiny_models, helsinki_graph):
    from engine.generation import layout as layout_module
    from engine.generation.options import GenerationOptions
    bvae, gmae, _, _, _ = tiny_models
    whole = layout_module.complete_city(helsinki_graph, bvae, gmae,
                                        GenerationOptions(keep_existing=False, prior_fraction=0.0))
    monkeypatch.setattr(layout_module, "DECODE_CHUNK", 7)
    parts = layout_module.complete_city(helsinki_graph, bvae, gmae,
                                        GenerationOptions(keep_existing=False, prior_fraction=0.0))
    # the same up to float32 rounding (matrix products of other batch sizes): GEOS may cut such a footprint
    # into another list of vertices (a collinear one more or less), so areas are compared, not vertices
    assert len(whole.footprints) > 0 and parts.block == whole.block
    assert np.allclose(parts.height, whole.height, rtol=1e-5)
    assert all(a.symmetric_difference(b).area <= 1e-4 * max(a.area, b.area)
               for a, b in zip(whole.footprints, parts.footprints))


@pytest.mark.parametrize("batch, workers", [(24, 2), (8, 3), (8, 5)])
def test_worker_processes_give_the_same_layout(monkeypatch, tiny_models, helsinki_graph, batch, workers):
    from engine.generation import layout as layout_module
    from engine.generation.options import GenerationOptions
    bvae, gmae, _, _, _ = tiny_models
    monkeypatch.setattr(layout_module, "DECODE_BATCH", batch)        # small batches: several rounds of turns
    monkeypatch.setattr(layout_module, "DECODE_CHUNK", 4 * batch)
    run = lambda n: layout_module.complete_city(helsinki_graph, bvae, gmae,
                                                GenerationOptions(keep_existing=False, prior_fraction=0.3, seed=2,
                                                                  workers=n))
    one, split = run(1), run(workers)
    assert len(one.generated_blocks) > batch * (workers - 1)          # every process decodes some blocks
    assert len(one.footprints) > 0 and split.block == one.block and split.source == one.source
    assert np.array_equal(split.height, one.height, equal_nan=True) and split.step == one.step
    assert split.confidence == one.confidence
    assert all(split.footprints.wkb(i) == one.footprints.wkb(i) for i in range(len(one.footprints)))


def test_drawn_bins_are_the_counts_of_cumulative_sums_below_the_draw():
    from engine.generation.generate import bin_distributions, draw_bins
    logits = torch.randn(50, 6, 8, generator=torch.Generator().manual_seed(3)) * 2        # (n, L, D)
    cumulative, log_normaliser = bin_distributions(logits)
    probabilities = torch.softmax(logits, 1)
    assert torch.allclose(cumulative / cumulative[:, -1:], probabilities.cumsum(1), atol=1e-6)
    assert torch.allclose(log_normaliser, torch.logsumexp(logits, 1), atol=1e-5)
    drawn = draw_bins(cumulative, torch.Generator().manual_seed(4))
    u = torch.rand((50, 1, 8), generator=torch.Generator().manual_seed(4)) * cumulative[:, -1:]
    assert torch.equal(drawn, torch.searchsorted(cumulative.transpose(1, 2).contiguous(),
                                                 u.transpose(1, 2).contiguous())[..., 0].clamp(max=5))
    many = draw_bins(cumulative[:1].expand(20000, -1, -1), torch.Generator().manual_seed(5))
    frequency = torch.stack([(many == k).float().mean(0) for k in range(6)], 0)
    assert torch.allclose(frequency, probabilities[0], atol=0.02)      # draws follow the distribution


def test_gmae_trains_and_completes_a_city(tmp_path, tiny_models, helsinki_graph):
    from osgeo import ogr
    from engine.generation.layout import complete_city
    from engine.graph.assign import open_space_blocks
    from engine.generation.layout_file import write_layout
    from engine.generation.options import GenerationOptions
    from engine.generation.schema import BUILDING_FIELDS
    bvae, gmae, codes, meta, _ = tiny_models
    open_space = open_space_blocks(helsinki_graph)              # parks, water: left empty
    assert meta["history"] and meta["history"][-1]["step"] == 30
    layout = complete_city(helsinki_graph, bvae, gmae, GenerationOptions(keep_existing=True, seed=0))
    sources = np.array(layout.source)
    occupied = helsinki_graph.n_buildings_per_block > 0         # completion keeps every existing building
    assert int((sources == "prior").sum()) == int(helsinki_graph.n_buildings_per_block[occupied].sum())
    assert set(layout.generated_blocks.tolist()) == set(np.flatnonzero(~occupied & ~open_space).tolist())
    path = str(tmp_path / "out.gpkg")
    write_layout(path, helsinki_graph, layout)
    data = ogr.Open(path)
    layer = data.GetLayerByName("buildings")
    names = [layer.GetLayerDefn().GetFieldDefn(i).GetName() for i in range(layer.GetLayerDefn().GetFieldCount())]
    coho = names[:len(BUILDING_FIELDS)]                              # then the kept buildings' OSM tags
    assert coho == [name for name, _ in BUILDING_FIELDS] and max(len(n) for n in coho) <= 10   # Shapefile-ready
    generation = complete_city(helsinki_graph, bvae, gmae,
                               GenerationOptions(keep_existing=False, prior_fraction=0.0, seed=0))
    assert set(generation.source) <= {"generated"}
    assert len(generation.generated_blocks) == helsinki_graph.n_blocks - open_space.sum()


def test_super_nodes_steer_but_never_appear(tiny_models, helsinki_graph):
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.generation.style import StyleSource, with_super_nodes
    bvae, gmae, codes, _, _ = tiny_models
    source = StyleSource.from_codes(codes, occupied=helsinki_graph.n_buildings_per_block > 0)
    prior = np.zeros(helsinki_graph.n_blocks, bool)
    generate = ~prior
    q, p, g, s, edges, xy = with_super_nodes(codes.q, prior, generate, codes.s, [tuple(e) for e in codes.edges],
                                             codes.centroids, source, 3, np.random.default_rng(0))
    n = helsinki_graph.n_blocks
    assert len(q) == n + 3 * n and p[n:].all() and not g[n:].any()
    assert all(i < n <= j for i, j in edges[len(codes.edges):])          # each super node joins one block
    layout = complete_city(helsinki_graph, bvae, gmae,
                           GenerationOptions(keep_existing=False, prior_fraction=0.0, style_strength=3, fill_open_space=True),
                           style=source)
    assert max(layout.block) < n and len(layout.generated_blocks) == n


def test_nearest_rows_equal_a_full_comparison_ties_to_the_lower_index(helsinki_graph):
    from engine.common.errors import InputError
    from engine.models.gmae import shape_inputs
    from engine.generation.layout import nearest_rows
    s = shape_inputs(helsinki_graph.features)
    # exact ties: the even rows of 0..6 of s three times over, the odd ones twice, rows 7 and 9 eight times and
    # row 8 nine times (more ties than the k-d tree's candidates: the full comparison decides)
    pool = np.concatenate([s[::2], s[:7], s[:7], np.repeat(s[7:10], 8, axis=0)])
    scale = pool.std(0) + 1e-6
    d = (((s / scale)[:, None, :] - (pool / scale)[None, :, :]) ** 2).sum(-1)
    for k in (1, 2, 4, len(pool) + 3):
        full = np.lexsort((np.broadcast_to(np.arange(len(pool)), d.shape), d), axis=1)[:, :min(k, len(pool))]
        assert np.array_equal(nearest_rows(s, pool, k), full)
    broken = s.copy()
    broken[3, 1] = np.nan
    with pytest.raises(InputError, match="1 blocks to generate have shape features that are not finite"):
        nearest_rows(broken, pool, 4)


def test_baselines_generate_every_block_and_copy_takes_the_nearest_shape(tiny_models, helsinki_graph):
    from engine.generation.layout import complete_city, nearest_rows
    from engine.generation.options import GenerationOptions
    bvae, gmae, codes, _, _ = tiny_models
    bank = gmae.bank
    assert len(bank.s) == int((codes.has_code & (codes.split == 0)).sum()) and bank.q.shape[1] == 8
    # the nearest shape of a bank block's own shape is itself; with k, nearest first and then the next ones
    assert np.array_equal(nearest_rows(bank.s[:5], bank.s, 1)[:, 0], np.arange(5))
    rows = nearest_rows(bank.s[:5], bank.s, 4)
    scale = bank.s.std(0) + 1e-6
    d = (((bank.s[:5, None] - bank.s[None]) / scale) ** 2).sum(-1)
    assert np.array_equal(rows[:, 0], np.arange(5))
    assert np.all(np.diff(np.take_along_axis(d, rows, 1), axis=1) >= 0)
    assert np.allclose(np.take_along_axis(d, rows, 1)[:, -1], np.sort(d, axis=1)[:, 3])
    n = helsinki_graph.n_blocks
    for method in ("copy", "independent", "random"):
        layout = complete_city(helsinki_graph, bvae, gmae,
                               GenerationOptions(keep_existing=False, prior_fraction=0.5, method=method, seed=1,
                                                fill_open_space=True))
        prior_blocks = {b for b, s in zip(layout.block, layout.source) if s == "prior"}
        assert not prior_blocks & set(layout.generated_blocks.tolist())
        assert len(prior_blocks) + len(layout.generated_blocks) == n
        again = complete_city(helsinki_graph, bvae, gmae,
                              GenerationOptions(keep_existing=False, prior_fraction=0.5, method=method, seed=1,
                                                fill_open_space=True))
        assert [f.wkb for f in again.footprints] == [f.wkb for f in layout.footprints]


def test_copy_draws_among_its_candidates(tiny_models):
    """copy with K candidates takes one of each block's K nearest shapes at random (seeded); with one, the
    nearest, without drawing from the random generator (so copy's default output is as before)."""
    from engine.generation.layout import copy_rows, nearest_rows
    _, gmae, codes, _, _ = tiny_models
    s, pool_s = codes.s, gmae.bank.s
    rng = np.random.default_rng(5)
    assert np.array_equal(copy_rows(s, pool_s, 1, rng), nearest_rows(s, pool_s, 1)[:, 0])
    assert rng.random() == np.random.default_rng(5).random()
    options = nearest_rows(s, pool_s, 4)
    drawn = copy_rows(s, pool_s, 4, np.random.default_rng(2))
    position = (options == drawn[:, None]).argmax(1)
    assert (options == drawn[:, None]).any(1).all() and len(set(position.tolist())) == 4
    assert np.array_equal(drawn, copy_rows(s, pool_s, 4, np.random.default_rng(2)))


def test_independent_ignores_the_neighbours(tiny_models, helsinki_graph):
    from engine.generation.generate import scheduled_generation
    bvae, gmae, codes, _, _ = tiny_models
    n = helsinki_graph.n_blocks
    prior = codes.has_code.copy()
    prior[: n // 2] = False
    first = scheduled_generation(gmae, codes.q, prior, ~prior, codes.s, [], codes.centroids, 1, seed=3)
    other = codes.q.copy()
    other[prior] = (other[prior] + 7) % gmae.config.levels                # change every neighbour's code
    second = scheduled_generation(gmae, other, prior, ~prior, codes.s, [], codes.centroids, 1, seed=3)
    assert np.array_equal(first.q[~prior], second.q[~prior])
    with_edges = scheduled_generation(gmae, other, prior, ~prior, codes.s, [tuple(e) for e in codes.edges],
                                      codes.centroids, 1, seed=3)
    assert not np.array_equal(first.q[~prior], with_edges.q[~prior])


def test_gmae_training_resumes_to_the_same_model(tmp_path, tiny_models):
    import torch
    from engine.common.model_file import load_checkpoint
    from engine.training.train_gmae import GMAETrainConfig, train_gmae
    from engine.models.gmae_model import load_gmae
    bvae, _, codes, _, _ = tiny_models
    config = GMAETrainConfig(steps=20, batch=3, eval_every=10, threads=1)
    train_gmae([codes], bvae, str(tmp_path / "whole.pt"), train=config, checkpoint=str(tmp_path / "w.ckpt"))
    assert load_checkpoint(str(tmp_path / "w.ckpt"))["step"] == 20
    # interrupt after the first evaluation: keep the step-10 checkpoint of a fresh run, then resume it
    stopped = config
    from engine.training import train_gmae as module

    class Stop(Exception):
        pass

    original = module.masked_loss
    calls = {"n": 0}

    def failing(model, batch):
        calls["n"] += 1
        if calls["n"] > 11 and model.training:
            raise Stop()
        return original(model, batch)

    module.masked_loss = failing
    try:
        train_gmae([codes], bvae, str(tmp_path / "resumed.pt"), train=stopped, checkpoint=str(tmp_path / "r.ckpt"))
    except Stop:
        pass
    finally:
        module.masked_loss = original
    assert load_checkpoint(str(tmp_path / "r.ckpt"))["step"] == 10
    train_gmae([codes], bvae, str(tmp_path / "resumed.pt"), train=stopped, checkpoint=str(tmp_path / "r.ckpt"),
               resume=True)
    whole, resumed = load_gmae(str(tmp_path / "whole.pt")), load_gmae(str(tmp_path / "resumed.pt"))
    for key, value in whole.state_dict().items():
        assert torch.allclose(value, resumed.state_dict()[key]), key


def test_pool_codes_come_from_the_candidates_and_keep_the_priors(tiny_models, helsinki_graph):
    """--codes-from pool: every generated block's code is one of its candidates' real codes, the most likely
    one under the GMAE's prediction; priors keep theirs; one candidate gives the copy baseline's codes."""
    from engine.generation.generate import CodePool, pick_from_pool
    from engine.generation.layout import complete_city, nearest_rows
    from engine.generation.options import GenerationOptions
    bvae, gmae, codes, _, _ = tiny_models
    pool_q = gmae.bank.q
    options = nearest_rows(codes.s, gmae.bank.s, 3)
    pool = CodePool(pool_q, options)
    prior = codes.has_code.copy()
    prior[::2] = False
    out = scheduled_generation(gmae, codes.q, prior, ~prior, codes.s, [tuple(e) for e in codes.edges],
                               codes.centroids, 4, seed=2, pool=pool)
    assert np.array_equal(out.q[prior], codes.q[prior])
    for b in np.flatnonzero(~prior):
        assert any(np.array_equal(out.q[b], pool_q[k]) for k in options[b])
    # the pick is the candidate with the highest mean log-probability of its bins
    features = torch.zeros(len(codes.q), gmae.config.hidden)
    blocks = np.arange(4)
    picked, score = pick_from_pool(gmae, features, blocks, pool, 1.0)
    with torch.inference_mode():
        logp = torch.log_softmax(gmae.logits(features[:4]), -1).numpy()
    for i, b in enumerate(blocks):
        scores = [logp[i, np.arange(pool_q.shape[1]), pool_q[k]].mean() for k in options[b]]
        assert np.isclose(score[i], max(scores), atol=1e-5)
        assert np.array_equal(picked[i], pool_q[options[b][int(np.argmax(scores))]])
    one = complete_city(helsinki_graph, bvae, gmae,
                        GenerationOptions(keep_existing=False, prior_fraction=0.0, candidates=1,
                                          seed=1))                               # pool: the default
    copy = complete_city(helsinki_graph, bvae, gmae,
                         GenerationOptions(keep_existing=False, prior_fraction=0.0, method="copy", seed=1))
    assert [f.wkb for f in one.footprints] == [f.wkb for f in copy.footprints]


def test_gmae_training_on_two_threads_is_deterministic(tmp_path, tiny_models, queens_pbf):
    """On two threads the GMAE's training was not repeatable before 0.9.4 (deterministic_ops): this test
    failed three times of three then. It shows on graphs this big, not on the Queens window."""
    import torch
    from engine.graph.citygraph import prepare
    from engine.training.train_gmae import GMAETrainConfig, train_gmae
    from engine.models.gmae_model import city_codes, load_gmae
    bvae = tiny_models[0]
    codes = city_codes(prepare([queens_pbf], name="queens"), bvae)
    config = GMAETrainConfig(steps=15, batch=16, eval_every=15, threads=2)
    names = ("a", "b", "c", "d")
    for name in names:
        train_gmae([codes], bvae, str(tmp_path / f"{name}.pt"), train=config)
    states = [load_gmae(str(tmp_path / f"{name}.pt")).state_dict() for name in names]
    for key, value in states[0].items():
        assert all(torch.equal(value, other[key]) for other in states[1:]), key
    assert not torch.are_deterministic_algorithms_enabled()       # the setting is restored after training
