"""Adapting the shipped GMAE to one city: its known blocks as self-supervised training data (issue 26).

A user completing partial city data holds the best training data there is for the job: the mapped part of
the same city. The GMAE's objective, predicting masked codes from the visible neighbours, needs no labels,
so ``adapt_gmae`` fine-tunes the GMAE on communities of the city's own known blocks (occupied, or known to
be empty), with the training's masked loss:

* **Held aside**: a share ``aside_share`` of the city's 1 km split cells with codes, whole, where it has at
  least ``min_cells`` of them (else that share of its coded blocks at random), never a training target; its
  masked cross-entropy, the rest of the city visible, is measured before the first step and every
  ``eval_every`` steps, and the weights of its lowest value are kept (early stopping after ``patience``
  evaluations without a new lowest, or at ``steps``, or at ``seconds``).
* **Code bank**: the city's known blocks join the shipped bank, so that generation (the code pool and
  ``copy``) draws from this city's layouts too.
* **One file**: the result is a GMAE file like the shipped one (``gmae_model.save_gmae``), with the sha256
  of the block VAE it goes with (``check_pair`` holds), and in its ``meta`` an ``adapted`` record: city,
  blocks used and held aside, steps, seconds, the held-aside loss before and after.

The block VAE is not adapted (its codes are what the GMAE predicts; changing its encoder changes every
code). A run is the same under a seed, unless ``seconds`` stops it before ``steps`` (a time cap depends on
the machine). Measured in docs/adapt.md (``make adapt-bench``).
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import asdict, dataclass
from typing import Dict, Optional, Tuple

import numpy as np

from ..common.errors import InputError
from ..common.progress import ProgressCallback, silent
from ..graph.citygraph import CityGraph
from ..models.bvae_data import TRAIN, VAL, split_cells

# torch and the models are imported where they are used, so that the QGIS tools can read ``AdaptConfig``'s
# defaults (their help and parameters) without importing torch


@dataclass(frozen=True)
class AdaptConfig:
    """How the GMAE is fine-tuned on one city."""

    steps: int = 150              # training steps at most
    seconds: float = 0.0          # a wall-time cap on the training steps (0: none; see the module docstring)
    batch: int = 8                # communities a step
    radius_m: float = 500.0       # community radius, as in training
    lr: float = 3e-4
    weight_decay: float = 0.01
    isolate: float = 0.1          # as in training
    eval_every: int = 10
    patience: int = 5             # evaluations without a lower held-aside loss before stopping
    aside_share: float = 0.2      # share of the city's coded cells (or blocks) held aside
    min_cells: int = 5            # whole cells are held aside where the city has at least this many
    min_blocks: int = 30          # fewer coded blocks than this: the city is too small to adapt to
    aside_batches: int = 4        # held-aside batches, drawn once
    seed: int = 0
    threads: int = 2


def aside_split(codes, config: AdaptConfig, rng: np.random.Generator) -> Tuple[np.ndarray, str]:
    """(split per block: TRAIN, VAL for the held-aside ones, -1 for blocks without a code; how they were
    chosen: ``cells`` or ``blocks``)."""
    coded = np.flatnonzero(codes.has_code)
    split = np.full(len(codes.has_code), -1, dtype=np.int64)
    split[coded] = TRAIN
    cells = split_cells(codes.centroids)
    unique = np.unique(cells[coded])
    if len(unique) >= config.min_cells:
        chosen = rng.choice(unique, size=max(1, int(round(config.aside_share * len(unique)))), replace=False)
        split[coded[np.isin(cells[coded], chosen)]] = VAL
        return split, "cells"
    chosen = rng.choice(coded, size=max(1, int(round(config.aside_share * len(coded)))), replace=False)
    split[chosen] = VAL
    return split, "blocks"


def adapt_gmae(graph: CityGraph, bvae, gmae, config: AdaptConfig = AdaptConfig(),
               progress: ProgressCallback = silent, codes=None) -> Tuple[object, Dict]:
    """The GMAE fine-tuned on ``graph``'s known blocks (module docstring) and its ``adapted`` record;
    ``codes``: the city's codes where the caller has them already. ``progress`` is called after every
    step (a callback that raises stops the work there). An InputError where the GMAE does not go with the
    block VAE or the city has fewer than ``min_blocks`` known blocks the block VAE can encode."""
    from ..common.runtime import deterministic_ops
    with deterministic_ops():
        return _adapt(graph, bvae, gmae, config, progress, codes)


def _adapt(graph, bvae, gmae, config: AdaptConfig, progress: ProgressCallback, codes):
    import torch
    from ..models.gmae_batches import batch_of_communities, batches_loss, masked_loss
    from ..models.gmae_model import CodeBank, check_pair, city_codes
    check_pair(gmae, bvae)
    started = time.monotonic()
    torch.manual_seed(config.seed)
    torch.set_num_threads(max(1, config.threads))
    rng = np.random.default_rng(config.seed)
    codes = codes or city_codes(graph, bvae, config.seed)
    known = int(codes.has_code.sum())
    if known < config.min_blocks:
        raise InputError(f"{graph.name}: {known} known blocks to learn from (occupied, or known to be empty); "
                         f"adapting needs at least {config.min_blocks}")
    split, aside_by = aside_split(codes, config, rng)
    city = dataclasses.replace(codes, split=split)
    aside = [batch_of_communities([city], rng, config.batch, config.radius_m, VAL, fixed_ratio=0.55)
             for _ in range(config.aside_batches)]
    model = copy.deepcopy(gmae)
    before = batches_loss(model, aside)
    best, best_state, since, history = before, {k: v.clone() for k, v in model.state_dict().items()}, 0, []
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    step = 0
    for step in range(1, config.steps + 1):
        model.train()
        loss = masked_loss(model, batch_of_communities([city], rng, config.batch, config.radius_m, TRAIN,
                                                       isolate=config.isolate))
        optimiser.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimiser.step()
        progress(step / config.steps, f"adapting: step {step}/{config.steps} loss {float(loss):.3f}")
        out_of_time = config.seconds > 0 and time.monotonic() - started >= config.seconds
        if step % config.eval_every == 0 or step == config.steps or out_of_time:
            value = batches_loss(model, aside)
            history.append({"step": step, "aside_ce": value})
            if value < best:
                best, best_state, since = value, {k: v.clone() for k, v in model.state_dict().items()}, 0
            else:
                since += 1
            if since >= config.patience or out_of_time:
                break
    model.load_state_dict(best_state)
    model.train(False)
    coded = np.flatnonzero(codes.has_code)
    model.bank = CodeBank(np.concatenate([gmae.bank.s, codes.s[coded].astype(np.float32)]),
                          np.concatenate([gmae.bank.q, codes.q[coded]]))
    model.bvae_sha256 = gmae.bvae_sha256
    record = {"city": graph.name, "known_blocks": known, "aside_blocks": int((split == VAL).sum()),
              "aside_by": aside_by, "steps": step, "best_step": max([0] + [h["step"] for h in history
                                                                          if h["aside_ce"] == best]),
              "seconds": round(time.monotonic() - started, 1), "aside_ce_before": before, "aside_ce_after": best,
              "history": history, "config": asdict(config)}
    model.meta = {**getattr(gmae, "meta", {}), "adapted": record}
    return model, record


def known_block_count(graph: CityGraph) -> int:
    """The blocks ``adapt_gmae`` can learn from: known (occupied, or known to be empty) and inside the data."""
    from ..models.bvae_data import trainable_blocks
    return len(trainable_blocks(graph))


def adapted_if_enough(graph: CityGraph, bvae, gmae, config: AdaptConfig = AdaptConfig(),
                      progress: ProgressCallback = silent) -> Tuple[object, Optional[Dict], str]:
    """``adapt_gmae``'s model and record where the city has at least ``min_blocks`` blocks to learn from,
    else the GMAE as it is and None; and a line for the log saying which."""
    known = known_block_count(graph)
    if known < config.min_blocks:
        return gmae, None, (f"Not adapted to {graph.name}: {known} known blocks, fewer than the "
                            f"{config.min_blocks} adapting needs")
    model, record = adapt_gmae(graph, bvae, gmae, config, progress)
    return model, record, adapted_line(record)


def adapted_line(record: Dict) -> str:
    """The log's account of an adaptation."""
    return (f"Adapted to {record['city']}: {record['known_blocks']} known blocks ({record['aside_blocks']} held aside "
            f"by {record['aside_by']}), {record['steps']} steps in {record['seconds']:g} s; held-aside "
            f"cross-entropy {record['aside_ce_before']:.3f} -> {record['aside_ce_after']:.3f}"
            + (" (no step lowered it: the shipped weights kept)" if record["best_step"] == 0 else ""))
