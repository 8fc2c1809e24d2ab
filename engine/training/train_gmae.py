"""Training the GMAE on communities (500 m subgraphs) of every training city, and its model file.

A city's codes: every block the BVAE learns from (occupied or known empty, not cut by the data extent) has
q_i, the DIM-Q bins of its BVAE mu; other blocks (unknown, at the edge) are context only, always masked and
never a target. The spatial split of the BVAE (whole 1 km cells) decides which blocks are training targets.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional, Sequence, TextIO

import numpy as np
import torch

from ..common.model_file import (check_run, load_checkpoint, restore_training, run_identity, save_checkpoint,
                                 training_state)
from ..common.progress import ProgressCallback, silent
from ..common.runtime import deterministic_ops
from ..models.bvae_data import TRAIN, VAL
from ..models.bvae_model import LoadedBVAE
from ..models.gmae import GMAE, GMAEConfig
from ..models.gmae_batches import batch_of_communities, batches_loss, masked_loss
from ..models.gmae_model import CityCodes, CodeBank, save_gmae
from .distributed import Ranks, combine_gradients, gather_rows, total


@dataclass(frozen=True)
class GMAETrainConfig:
    steps: int = 2000
    batch: int = 16
    radius_m: float = 500.0
    lr: float = 1e-3
    weight_decay: float = 0.01   # AdamW's; 0.1 and 0.5 measured no better (docs/gmae.md)
    seed: int = 0
    threads: int = 2
    eval_every: int = 200
    isolate: float = 0.1     # share of training blocks whose edges are dropped in each batch
    mask_low: float = 0.5    # the mask ratio: N(0.55, 0.25) truncated to [mask_low, mask_high]
    mask_high: float = 1.0


def validation_batches(cities: Sequence[CityCodes], train: GMAETrainConfig, ranks: Ranks = Ranks()) -> List[Dict]:
    """The fixed validation batches of a training: communities of the validation cells, 55 % masked, drawn
    from the seed (and the rank), so every run of one seed on the same cities scores on the same ones."""
    rng = np.random.default_rng(train.seed + 1 if not ranks.distributed else [train.seed + 1, ranks.rank])
    batch = max(1, round(train.batch / ranks.world))
    return [batch_of_communities(cities, rng, batch, train.radius_m, VAL, fixed_ratio=0.55) for _ in range(4)]


@deterministic_ops()
def train_gmae(cities: List[CityCodes], bvae: LoadedBVAE, output: str, config: Optional[GMAEConfig] = None,
               train: GMAETrainConfig = GMAETrainConfig(), progress: ProgressCallback = silent,
               log: Optional[TextIO] = None, checkpoint: Optional[str] = None, resume: bool = False,
               ranks: Ranks = Ranks(), names: Optional[List[str]] = None) -> Dict:
    """Train on communities of the training cells; keep the weights of the best validation loss.

    A checkpoint (model, optimiser, schedule, both random states, history) is written at every evaluation;
    ``resume`` continues from it and ends with the same model as an uninterrupted run. Under torchrun
    (``ranks``) ``cities`` is this rank's shard (``names``: every rank's cities, for the model card): each
    rank draws ``batch / world`` communities a step and the gradients are combined (``engine.training.distributed``).
    """
    torch.manual_seed(train.seed)                 # the same initial weights on every rank
    torch.set_num_threads(max(1, train.threads))
    rng = np.random.default_rng(train.seed if not ranks.distributed else [train.seed, ranks.rank])
    config = config or GMAEConfig(dims=bvae.dimq.centres.shape[0], levels=bvae.dimq.levels)
    model = GMAE(config, torch.from_numpy(bvae.dimq.centres))
    if ranks.distributed:
        torch.manual_seed(train.seed * 1000 + ranks.rank)       # each rank's own dropout
    optimiser = torch.optim.AdamW(model.parameters(), lr=train.lr, weight_decay=train.weight_decay)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=train.lr, total_steps=train.steps)
    local_train = sum(int(c.in_split(TRAIN).sum()) for c in cities)
    weight = local_train / max(total(local_train, ranks), 1.0)   # this rank's share of each step
    batch = max(1, round(train.batch / ranks.world))
    local_val = sum(int(c.in_split(VAL).sum()) for c in cities)
    all_val = total(local_val, ranks)
    val_weight = local_val / max(all_val, 1.0)
    val_batches = validation_batches(cities, train, ranks) if local_val else []
    checkpoint = (checkpoint or output + ".ckpt") + (f".rank{ranks.rank}" if ranks.distributed else "")
    history, best, best_state, first, spent = [], float("inf"), None, 1, 0.0
    run = run_identity(cities=[c.name for c in cities], config=asdict(config), bvae=bvae.sha256(),
                       train={k: v for k, v in asdict(train).items() if k != "threads"}, world=ranks.world)
    if resume and os.path.exists(checkpoint):
        state = load_checkpoint(checkpoint)
        check_run(state, run, checkpoint)
        restore_training(state, model, optimiser, schedule, checkpoint)
        rng.bit_generator.state = json.loads(state["numpy_rng"])
        first, best, best_state = int(state["step"]) + 1, float(json.loads(state["best"])), state["best_state"]
        history, spent = json.loads(state["history"]), float(json.loads(state["seconds"]))
    started, running = time.monotonic() - spent, 0.0
    for step in range(first, train.steps + 1):
        model.train()
        loss = masked_loss(model, batch_of_communities(cities, rng, batch, train.radius_m, isolate=train.isolate,
                                                       mask_range=(train.mask_low, train.mask_high)))
        optimiser.zero_grad()
        loss.backward()
        combine_gradients(model, weight, ranks)
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimiser.step()
        schedule.step()
        running += float(loss) * weight
        progress(step / train.steps, f"step {step}/{train.steps} loss {float(loss):.3f}")
        if step % train.eval_every == 0 or step == train.steps:
            local = batches_loss(model, val_batches) if val_batches else 0.0
            count = (step - 1) % train.eval_every + 1
            train_ce = total(running, ranks) / count
            val = total(local * val_weight, ranks) if all_val else train_ce
            record = {"step": step, "seconds": round(time.monotonic() - started, 1), "train_ce": train_ce,
                      "val_ce": val}
            running = 0.0
            history.append(record)
            if log is not None and ranks.main:
                log.write(json.dumps(record) + "\n")
                log.flush()
            if val < best:
                best, best_state = val, {k: v.clone() for k, v in model.state_dict().items()}
            save_checkpoint(checkpoint, {**training_state(model, optimiser, schedule), "run": run,
                                         "numpy_rng": json.dumps(rng.bit_generator.state), "step": step,
                                         "best": json.dumps(best), "best_state": best_state,
                                         "history": json.dumps(history),
                                         "seconds": json.dumps(time.monotonic() - started)})
    if best_state is not None:
        model.load_state_dict(best_state)
    meta = {"cities": names or [c.name for c in cities], "train": asdict(train), "history": history,
            "best_val_ce": best, "seconds": round(time.monotonic() - started, 1), "processes": ranks.world}
    local_bank = CodeBank.of(cities)
    bank = CodeBank(gather_rows(local_bank.s, ranks), gather_rows(local_bank.q, ranks))
    if ranks.main:
        save_gmae(output, model, meta, bank, bvae.sha256())
    return meta
