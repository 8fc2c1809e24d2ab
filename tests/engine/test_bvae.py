"""Block VAE data, DIM-Q, model file and a tiny training run on real Queens blocks."""

import numpy as np
import pytest
import torch

from engine.common.errors import InputError
from engine.footprints.codec import CodecConfig, F, decode_block, encode_block
from engine.models.bvae import BVAEConfig
from engine.models.bvae_data import (BlockArrays, Normaliser, SPLIT_SHARES, TEST, TRAIN, VAL, built_share,
                                     drop_buildings, encode_graphs, flip, model_inputs, slots_from_outputs,
                                     split_of)
from engine.models.bvae_model import load_model
from engine.models.dimq import DimQ, sample_sigma
from engine.training.train_bvae import TrainConfig, train_bvae


@pytest.fixture(scope="module")
def city_arrays(helsinki_graph):
    """The demo city's encoded blocks (on a fresh clone too)."""
    return encode_graphs([helsinki_graph])


def test_spatial_split_keeps_cells_whole(queens_window_graph):
    g = queens_window_graph
    split = split_of(g.name, g.centroids)
    cells = np.floor(g.centroids / 1000.0).astype(int)
    for cell in np.unique(cells, axis=0):
        inside = np.all(cells == cell, axis=1)
        assert len(set(split[inside].tolist())) == 1
    assert np.array_equal(split, split_of(g.name, g.centroids))          # deterministic
    big = split_of("x", np.random.default_rng(0).uniform(0, 20000, (5000, 2)))
    shares = np.bincount(big, minlength=3) / len(big)
    assert shares == pytest.approx(SPLIT_SHARES, abs=0.03)


def test_encoded_arrays(city_arrays, helsinki_graph):
    a = city_arrays
    assert a.slots.shape[1:] == (240, 9) and a.mask.shape[1:] == (16, 16) and a.frame.shape[1] == 13
    assert len(a) == int((helsinki_graph.known & ~helsinki_graph.at_edge).sum())
    assert a.mask.mean() > 0.8                                           # the axis frame mostly lies inside
    assert set(np.unique(a.split)) <= {TRAIN, VAL, TEST, -1}     # -1: a cell not well mapped


def test_dataset_file_round_trip(tmp_path, city_arrays):
    path = str(tmp_path / "blocks.npz")
    city_arrays.save(path)
    back = BlockArrays.load(path)
    assert np.array_equal(back.slots, city_arrays.slots, equal_nan=True) and back.cities == city_arrays.cities


def test_model_features_invert(city_arrays):
    slots = city_arrays.slots
    norm = Normaliser.fit(slots, 6, 40)
    t = model_inputs(slots, norm)
    logits = np.where(t["exists"] > 0.5, 10.0, -10.0)
    shape_logits = np.eye(6)[t["shape"]] * 10
    back = slots_from_outputs(logits, t["continuous"], shape_logits, t["height"], norm)
    live = slots[..., F["exists"]] > 0.5
    for name in ("exists", "pos_x", "pos_y", "size_x", "size_y", "rotation", "fill", "shape"):
        assert np.allclose(back[..., F[name]][live], slots[..., F[name]][live], atol=1e-4), name
    known = live & np.isfinite(slots[..., F["height"]])
    assert np.allclose(back[..., F["height"]][known], slots[..., F["height"]][known], rtol=1e-4)


def test_flips_mirror_the_decoded_layout(queens_window_graph):
    """Flipping a block's slots along / across its straight axis decodes to the mirror image."""
    g = queens_window_graph
    occupied = np.flatnonzero(g.n_buildings_per_block > 5)
    for b in occupied[:10]:
        members = g.buildings_of(b)
        encoded = encode_block(g.blocks[b], [g.buildings[i] for i in members], g.heights[members])
        if len(encoded.frame.axis.points) != 2:
            continue
        mask, frame = np.zeros((1, 16, 16), np.float32), np.zeros((1, 13), np.float32)

        def centres(slots):
            footprints, _, _ = decode_block(encoded.frame, slots)
            return encoded.frame.to_canonical(np.array([f.centroid.coords[0] for f in footprints]))

        original = centres(encoded.slots)
        for along, across, sign in ((True, False, (-1, 1)), (False, True, (1, -1)), (True, True, (-1, -1))):
            flipped, _, _ = flip(encoded.slots[None], mask, frame, 6, 40, along, across)
            mirrored = centres(flipped[0])
            expected = np.array(sorted(map(tuple, np.round(original * sign, 3))))
            assert np.allclose(np.array(sorted(map(tuple, np.round(mirrored, 3)))), expected, atol=0.01)
        return
    pytest.skip("no straight-axis block with buildings in the window")


def test_dimq_equal_percentile_bins():
    mu = np.random.default_rng(0).normal(size=(2000, 3)).astype(np.float32)
    q = DimQ.fit(mu, 20)
    codes = q.quantise(mu)
    assert codes.min() == 0 and codes.max() == 19
    counts = np.stack([np.bincount(codes[:, d], minlength=20) for d in range(3)])
    assert counts.min() >= 90 and counts.max() <= 110                   # equal shares of the training mu
    error = np.abs(q.dequantise(codes) - mu).mean()
    assert error < np.abs(DimQ.fit(mu, 5).dequantise(DimQ.fit(mu, 5).quantise(mu)) - mu).mean()
    bank = np.abs(mu[:10])
    assert sample_sigma(bank, 7, np.random.default_rng(1)).shape == (7, 3)


def test_tiny_training_run_learns_and_writes_a_loadable_model(tmp_path, city_arrays):
    arrays = city_arrays
    path = str(tmp_path / "bvae.pt")
    config = BVAEConfig(hidden=16, heads=2, depth=2, latent=8, cond=16)
    meta = train_bvae(arrays, path, config, TrainConfig(epochs=4, batch=16, lr=3e-3, threads=1))
    history = meta["history"]
    assert history[-1]["train_total"] < history[0]["train_total"]
    loaded = load_model(path)
    assert loaded.model.config == config and loaded.dimq.levels == 20
    assert loaded.sigma_bank.shape == (meta["train_blocks"], 8)
    # the same seed gives the same weights
    train_bvae(arrays, str(tmp_path / "again.pt"), config, TrainConfig(epochs=4, batch=16, lr=3e-3, threads=1))
    again = load_model(str(tmp_path / "again.pt"))
    for (k, v), (_, w) in zip(loaded.model.state_dict().items(), again.model.state_dict().items()):
        assert torch.equal(v, w), k


def test_interrupted_training_resumes_to_the_same_model(tmp_path, city_arrays, monkeypatch):
    from engine.training import train_bvae as module
    config, train = BVAEConfig(hidden=16, heads=2, depth=1, latent=8, cond=16), TrainConfig(epochs=3, batch=32,
                                                                                              threads=1)
    train_bvae(city_arrays, str(tmp_path / "whole.pt"), config, train, checkpoint=str(tmp_path / "w.ckpt"))
    original, calls = module.losses, {"n": 0}
    per_epoch = int(np.ceil((city_arrays.split == TRAIN).sum() / train.batch))

    def interrupted(*args):
        calls["n"] += 1
        if calls["n"] > per_epoch * 2:                        # stop inside the third epoch
            raise KeyboardInterrupt
        return original(*args)

    monkeypatch.setattr(module, "losses", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train_bvae(city_arrays, str(tmp_path / "resumed.pt"), config, train, checkpoint=str(tmp_path / "r.ckpt"))
    monkeypatch.setattr(module, "losses", original)
    train_bvae(city_arrays, str(tmp_path / "resumed.pt"), config, train, checkpoint=str(tmp_path / "r.ckpt"),
               resume=True)
    whole, resumed = load_model(str(tmp_path / "whole.pt")), load_model(str(tmp_path / "resumed.pt"))
    for key, value in whole.model.state_dict().items():
        assert torch.allclose(value, resumed.model.state_dict()[key]), key


def test_bad_model_files(tmp_path):
    with pytest.raises(InputError, match="no such model"):
        load_model(str(tmp_path / "missing.pt"))
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a model at all")
    with pytest.raises(InputError, match="not a readable model"):
        load_model(str(junk))
    other = tmp_path / "other.pt"
    torch.save({"format": "something-else"}, other)
    with pytest.raises(InputError, match="not a COHO block VAE"):
        load_model(str(other))


def tiny_step(arrays, **changes):
    """A tiny model with ``changes`` to its config, one forward and backward pass over 8 real blocks."""
    from engine.models.bvae import BVAE, losses
    from engine.models.bvae_model import to_tensors
    config = BVAEConfig(hidden=16, heads=2, depth=1, latent=8, cond=16, **changes)
    model = BVAE(config, 15)
    t = to_tensors(arrays, np.arange(8), Normaliser.fit(arrays.slots, 6, 40), CodecConfig())
    out, mu, log_sigma, _ = model(t["features"], t["mask"], t["frame"])
    parts = losses(config, out, t, mu, log_sigma)
    parts["total"].backward()
    return model, out, parts


def test_row_count_head_decides_existence(city_arrays):
    """With row counts, a row's first n columns exist, n predicted per row; it trains without errors."""
    model, out, parts = tiny_step(city_arrays, row_counts=True)
    assert float(parts["counts"]) > 0
    live = model.existence(out).view(8, 6, 40) > 0
    counts = live.sum(-1)
    assert torch.equal(live, torch.arange(40)[None, None, :] < counts[..., None])   # a prefix of each row


def test_evaluation_rows_on_a_tiny_model(tmp_path, city_arrays, helsinki_graph):
    from engine.evaluation.bvae_eval import evaluate_bvae
    path = str(tmp_path / "tiny.pt")
    train_bvae(city_arrays, path, BVAEConfig(hidden=16, heads=2, depth=1, latent=8, cond=16),
               TrainConfig(epochs=2, batch=16, threads=1))
    results = evaluate_bvae(load_model(path), [helsinki_graph], train_arrays=city_arrays, levels=(5, 20),
                            kmeans_k=8, vq_epochs=1, split=TRAIN, refine_steps=3)
    assert set(results) == {"codec", "bvae", "dimq_l5", "dimq_l20", "dimq_l20_tidied", "bvae_refined",
                            "dimq_l20_refined", "kmeans", "vq"}
    for row in results.values():
        assert {"pos_err_pct", "count_err_pct", "coverage_err_pct"} <= set(row) and row["n_test_blocks"] > 10
        assert row["by_city"]["helsinki"]["pos_err_pct"] == pytest.approx(row["pos_err_pct"])
    tidied = results["dimq_l20_tidied"]        # as generation writes them: inside the block, no overlaps
    assert tidied["overlap_pct"] < 1e-6 and tidied["out_block_pct"] < 1e-6
    codec = results["codec"]                   # the codec's round trip: every building in its slot, no model
    assert codec["count_err_pct"] < results["dimq_l20"]["count_err_pct"] or codec["count_err_pct"] < 1.0
    for name, row in results.items():          # added error = the row minus the codec, inside its interval
        for key in ("pos_err_pct", "coverage_err_pct"):
            added, low, high = row["added"][key]
            assert added == pytest.approx(row[key] - codec[key], abs=1e-9)
            assert low <= added + 1e-9 and added - 1e-9 <= high
    assert all(abs(v) < 1e-9 for v in sum(results["codec"]["added"].values(), []))
    assert results["bvae"]["added"]["pos_err_pct"][1] > 0     # a 2-epoch model adds position error for sure


def test_well_mapped_cells_leave_sparsely_mapped_blocks_as_context(queens_window_graph):
    """Emptying most blocks of one cell (as an incomplete mapping would) takes the cell out of every split;
    its blocks stay in the graph (split -1), the other cells keep theirs."""
    import dataclasses
    from engine.models.bvae_data import block_split, split_cells, well_mapped
    g = queens_window_graph
    before = well_mapped(g)
    assert before.mean() > 0.9                                    # Queens is mapped nearly completely
    cells = split_cells(g.centroids)
    biggest = np.bincount(cells).argmax()
    assert before[cells == biggest].all()
    inside = np.flatnonzero(cells == biggest)
    emptied = set(inside[: int(0.7 * len(inside))].tolist())      # 70 % of the cell's blocks lose their buildings
    owner = np.array([-1 if b in emptied else b for b in g.building_block])
    sparse = dataclasses.replace(g, building_block=owner)
    mapped = well_mapped(sparse)
    assert not mapped[inside].any() and np.array_equal(mapped[cells != biggest], before[cells != biggest])
    split = block_split(sparse)
    assert (split[inside] == -1).all()
    assert (split[cells != biggest] >= 0).sum() > 0


def test_refining_mu_lowers_the_reconstruction_loss_and_leaves_the_model_as_it_was(tmp_path, city_arrays):
    from engine.models.bvae import reconstruction_loss
    from engine.models.bvae_model import encode_all, refine_mu, to_tensors
    path = str(tmp_path / "tiny.pt")
    train_bvae(city_arrays, path, BVAEConfig(hidden=16, heads=2, depth=1, latent=8, cond=16),
               TrainConfig(epochs=2, batch=16, threads=1))
    loaded = load_model(path)
    model = loaded.model
    index = np.arange(min(40, len(city_arrays)))
    mu, _ = encode_all(model, city_arrays, index, loaded.norm, loaded.codec)
    before = [p.detach().clone() for p in model.parameters()]
    first = next(model.parameters())
    first.requires_grad_(False)                                      # mixed flags come back as they were
    model.train(True)
    with torch.inference_mode():                                     # a caller in inference mode
        refined = refine_mu(model, city_arrays, index, mu, loaded.norm, loaded.codec, steps=20)
    t = to_tensors(city_arrays, index, loaded.norm, loaded.codec)

    def reconstruction(z):
        model.train(False)
        with torch.no_grad():
            cond = model.condition(t["mask"], t["frame"])
            return float(reconstruction_loss(model.config, model.decode(torch.from_numpy(z), cond), t))

    assert model.training                                            # the mode it came in
    assert refined.shape == mu.shape and reconstruction(refined) < reconstruction(mu) - 0.1
    assert all(torch.equal(a, b) for a, b in zip(before, model.parameters()))       # decoder frozen
    assert not first.requires_grad and all(p.requires_grad for p in list(model.parameters())[1:])
    again = refine_mu(model, city_arrays, index, mu, loaded.norm, loaded.codec, steps=20)
    assert np.array_equal(again, refined)                            # deterministic
    assert np.array_equal(refine_mu(model, city_arrays, index, mu, loaded.norm, loaded.codec, steps=0), mu)


def test_training_with_refined_targets_logs_their_loss(tmp_path, city_arrays):
    meta = train_bvae(city_arrays, str(tmp_path / "tiny.pt"),
                      BVAEConfig(hidden=16, heads=2, depth=1, latent=8, cond=16),
                      TrainConfig(epochs=1, batch=16, threads=1, refine_steps=2))
    assert meta["history"][0]["train_refine"] > 0 and np.isfinite(meta["history"][0]["train_total"])


def test_dropping_buildings_keeps_the_others_packed_in_order(city_arrays):
    """The augmentation removes about its share of the buildings; the rest keep their features and order,
    packed at the start of their rows."""
    slots = city_arrays.slots
    dropped = drop_buildings(slots, 6, 40, 0.2, np.random.default_rng(0))
    before, after = slots[..., F["exists"]] > 0.5, dropped[..., F["exists"]] > 0.5
    assert 0.75 < after.sum() / before.sum() < 0.85
    rows_before, rows_after = slots.reshape(len(slots), 6, 40, -1), dropped.reshape(len(slots), 6, 40, -1)
    live = rows_after[..., F["exists"]] > 0.5
    assert not np.any(~live[..., :-1] & live[..., 1:])                    # packed: no gap before a building
    for b in range(0, len(slots), 7):
        for r in range(6):
            kept = rows_after[b, r][live[b, r], F["pos_x"]]
            original = rows_before[b, r][rows_before[b, r][:, F["exists"]] > 0.5, F["pos_x"]]
            position = [int(np.flatnonzero(original == x)[0]) for x in kept]
            assert position == sorted(position)                           # a subsequence of the row
    assert np.array_equal(drop_buildings(slots, 6, 40, 0.0, np.random.default_rng(0)), slots, equal_nan=True)


def test_a_predicted_built_share_scales_the_decoded_sizes(city_arrays):
    """Decoding with a block's log built share gives back that share (up to the scaling limit), by one size
    factor per block; blocks without buildings are left as they are."""
    slots = city_arrays.slots
    norm = Normaliser.fit(slots, 6, 40)
    t = model_inputs(slots, norm)
    logits, shape_logits = np.where(t["exists"] > 0.5, 10.0, -10.0), np.eye(6)[t["shape"]] * 10
    share = built_share(slots)
    assert np.all(share[t["built"]] > 0) and np.all(share[~t["built"]] == 0)
    target = np.log(np.maximum(share * 1.2, 1e-6))                       # 20 % more built area
    back = slots_from_outputs(logits, t["continuous"], shape_logits, t["height"], norm, log_share=target)
    assert np.allclose(built_share(back)[t["built"]], 1.2 * share[t["built"]], rtol=1e-3)
    live = slots[..., F["exists"]] > 0.5
    ratio = back[..., F["size_x"]][live] / slots[..., F["size_x"]][live]
    assert np.allclose(ratio, np.sqrt(1.2), rtol=1e-3)
    far = slots_from_outputs(logits, t["continuous"], shape_logits, t["height"], norm, log_share=target + 3.0)
    assert np.allclose(built_share(far)[t["built"]], 1.5 ** 2 * share[t["built"]], rtol=1e-3)   # the limit


def test_block_heads_train_and_the_count_head_decides_how_many_exist(city_arrays):
    model, out, parts = tiny_step(city_arrays, share_head=True, block_count=True)
    assert float(parts["share"]) > 0 and float(parts["block_count"]) > 0
    assert model.share_head[0].weight.grad.abs().sum() > 0
    out["log_count"] = torch.log1p(torch.tensor([0.0, 1, 2, 3, 5, 8, 13, 240]))
    live = model.existence(out) > 0
    assert live.sum(1).tolist() == [0, 1, 2, 3, 5, 8, 13, 240]
    for b in range(8):                       # the kept slots are the most probable ones
        kept, rest = out["exists"][b][live[b]], out["exists"][b][~live[b]]
        assert len(kept) == 0 or len(rest) == 0 or kept.min() >= rest.max()
