"""Training the GMAE on communities (500 m subgraphs) of every training city, and its model file.

A city's codes: every block the BVAE learns from (occupied or known empty, not cut by the data extent) has
q_i, the DIM-Q bins of its BVAE mu; other blocks (unknown, at the edge) are context only, always masked and
never a target. The spatial split of the BVAE (whole 1 km cells) decides which blocks are training targets.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional, Sequence, TextIO, Tuple

import numpy as np
import torch

from .adjacency import community
from .bvae_data import TRAIN, VAL, BlockArrays, block_split, encode_graphs, trainable_blocks
from .distributed import Ranks, combine_gradients, gather_rows, total
from .citygraph import CityGraph
from .errors import InputError
from .model_file import (build_model, config_from, json_text, load_checkpoint, load_payload, load_state, require,
                         restore_training, run_identity, check_run, save_checkpoint, save_payload,
                         training_state)
from .gmae import GMAE, GMAEConfig, mask_ratio, shape_inputs
from .graph_layers import TableNeighbours, neighbour_table
from .progress import ProgressCallback, silent, substep
from .runtime import deterministic_ops
from .train_bvae import LoadedBVAE, encode_all

MODEL_FORMAT = "coho-gmae/1"


@dataclass
class CityCodes:
    name: str
    q: np.ndarray          # (n, D) int64, -1 where the block has no code
    has_code: np.ndarray   # (n,) bool
    split: np.ndarray      # (n,) 0 / 1 / 2
    s: np.ndarray          # (n, 4) network inputs of s_i
    centroids: np.ndarray  # (n, 2) metres
    edges: np.ndarray      # (m, 2)


#: blocks a city's codes are made the codec's arrays of between two progress reports (``city_codes``)
ENCODE_PIECE = 16
#: the share of ``city_codes``' progress that the codec's arrays take (then the BVAE encoder's batches)
ENCODE_SHARE = 0.8


def city_codes(graph: CityGraph, bvae: LoadedBVAE, seed: int = 0,
               only: Optional[np.ndarray] = None, progress: Optional[ProgressCallback] = None) -> CityCodes:
    """q_i of every block the BVAE can encode (``has_code``); the rest marked as having no code.

    ``only`` (bool per block) encodes just those blocks (e.g. the priors of a generation): the others that
    could have a code keep ``has_code`` but their q stays -1. ``progress``, if given, is called after every
    ``ENCODE_PIECE`` blocks made the codec's arrays and after each batch of the BVAE encoder; a callback
    that raises (``progress.Cancelled``) stops the work there. The codes are the same with and without it
    (each block's arrays are its own; the encoder's batches are the same).
    """
    has_code = np.zeros(graph.n_blocks, dtype=bool)
    has_code[trainable_blocks(graph)] = True
    wanted = np.flatnonzero(has_code & (True if only is None else only))
    if progress is None:
        arrays = encode_graphs([graph], bvae.codec, seed=seed, blocks=[wanted])
    else:
        arrays = _encoded_in_pieces(graph, bvae, seed, wanted, progress)
    q = np.full((graph.n_blocks, bvae.dimq.centres.shape[0]), -1, dtype=np.int64)
    if len(arrays):
        mu, _ = encode_all(bvae.model, arrays, np.arange(len(arrays)), bvae.norm, bvae.codec,
                           progress=None if progress is None else substep(progress, ENCODE_SHARE, 1.0))
        q[arrays.block.astype(int)] = bvae.dimq.quantise(mu)
    return CityCodes(graph.name, q, has_code, block_split(graph, seed), shape_inputs(graph.features),
                     graph.centroids, graph.edges)


def _encoded_in_pieces(graph: CityGraph, bvae: LoadedBVAE, seed: int, wanted: np.ndarray,
                       progress: ProgressCallback) -> BlockArrays:
    """``encode_graphs`` of ``wanted``, ``ENCODE_PIECE`` blocks at a time with a progress report after each:
    the same arrays as in one call."""
    pieces = []
    for start in range(0, max(len(wanted), 1), ENCODE_PIECE):
        pieces.append(encode_graphs([graph], bvae.codec, seed=seed, blocks=[wanted[start:start + ENCODE_PIECE]]))
        progress(ENCODE_SHARE * min(start + ENCODE_PIECE, len(wanted)) / max(len(wanted), 1), "encoding blocks")
    return BlockArrays(*(np.concatenate([getattr(p, k) for p in pieces]) for k in BlockArrays.FIELDS),
                       [graph.name])


def batch_of_communities(cities: Sequence[CityCodes], rng: np.random.Generator, size: int, radius_m: float,
                         split: int = TRAIN, fixed_ratio: Optional[float] = None,
                         isolate: float = 0.0, mask_range: Tuple[float, float] = (0.5, 1.0)
                         ) -> Dict[str, torch.Tensor]:
    """``size`` communities around random target blocks, concatenated into one graph, with their masks.

    ``isolate``: the share of blocks that lose every edge, so that the model also learns to predict a block
    from its shape alone (the ``independent`` baseline) and leans less on any one neighbour.
    """
    weights = np.array([(c.has_code & (c.split == split)).sum() for c in cities], dtype=float)
    if weights.sum() == 0:
        raise InputError("no block with a code in the requested split")
    qs, masked, targets, s, edges, centres_xy = [], [], [], [], [], []
    offset = 0
    for _ in range(size):
        city = cities[rng.choice(len(cities), p=weights / weights.sum())]
        candidates = np.flatnonzero(city.has_code & (city.split == split))
        nodes = community(city.centroids, int(rng.choice(candidates)), radius_m)
        alone = set(np.flatnonzero(rng.random(len(nodes)) < isolate).tolist()) if isolate > 0 else set()
        local = {int(n): k for k, n in enumerate(nodes)}
        sub = [(local[int(i)] + offset, local[int(j)] + offset) for i, j in city.edges
               if int(i) in local and int(j) in local and local[int(i)] not in alone and local[int(j)] not in alone]
        target = city.has_code[nodes] & (city.split[nodes] == split)
        ratio = fixed_ratio if fixed_ratio is not None else mask_ratio(rng, low=mask_range[0], high=mask_range[1])
        chosen = np.flatnonzero(target)
        hidden = rng.choice(chosen, size=max(1, math.ceil(ratio * len(chosen))), replace=False)
        mask = ~city.has_code[nodes]              # blocks without a code are always masked (context only)
        mask[hidden] = True
        is_target = np.zeros(len(nodes), dtype=bool)
        is_target[hidden] = True
        qs.append(city.q[nodes])
        masked.append(mask)
        targets.append(is_target)
        s.append(city.s[nodes])
        edges.extend(sub)
        centres_xy.append(city.centroids[nodes])
        offset += len(nodes)
    return graph_tensors(np.concatenate(qs), np.concatenate(masked), np.concatenate(s), edges,
                         np.concatenate(centres_xy), np.concatenate(targets))


def graph_tensors(q, masked, s, edges, centroids, targets=None) -> Dict[str, torch.Tensor]:
    table, mask = neighbour_table(len(q), edges)
    distance = np.hypot(*(centroids[:, None, :] - centroids[table.numpy()]).transpose(2, 0, 1)) / 1000.0
    out = {"q": torch.from_numpy(np.asarray(q, dtype=np.int64)), "masked": torch.from_numpy(np.asarray(masked)),
           "s": torch.from_numpy(np.asarray(s, dtype=np.float32)), "table": table, "mask": mask,
           "distance": torch.from_numpy(np.where(mask.numpy(), distance, 0.0).astype(np.float32))}
    if targets is not None:
        out["targets"] = torch.from_numpy(np.asarray(targets))
    return out


def masked_loss(model: GMAE, batch: Dict[str, torch.Tensor]) -> torch.Tensor:
    logits, _ = model(batch["q"], batch["masked"], batch["s"], TableNeighbours(batch["table"], batch["mask"]),
                      batch["distance"])
    t = batch["targets"]
    return torch.nn.functional.cross_entropy(logits[t].reshape(-1, model.config.levels), batch["q"][t].reshape(-1))


@dataclass(frozen=True)
class GMAETrainConfig:
    steps: int = 2000
    batch: int = 16
    radius_m: float = 500.0
    lr: float = 1e-3
    weight_decay: float = 1e-5
    seed: int = 0
    threads: int = 2
    eval_every: int = 200
    isolate: float = 0.1     # share of training blocks whose edges are dropped in each batch
    mask_low: float = 0.5    # the mask ratio: N(0.55, 0.25) truncated to [mask_low, mask_high]
    mask_high: float = 1.0


@dataclass
class CodeBank:
    """The training blocks' shape inputs and codes: what the ``copy`` baseline copies from."""

    s: np.ndarray   # (n, 4) float32
    q: np.ndarray   # (n, D) codes

    @classmethod
    def of(cls, cities: Sequence[CityCodes], split: int = TRAIN) -> "CodeBank":
        rows = [(c.s[k], c.q[k]) for c in cities for k in np.flatnonzero(c.has_code & (c.split == split))]
        dims = cities[0].q.shape[1] if cities else 0
        return cls(np.array([r[0] for r in rows], np.float32).reshape(-1, 4),
                   np.array([r[1] for r in rows], np.int64).reshape(-1, dims))


def save_gmae(path: str, model: GMAE, meta: Dict, bank: CodeBank, bvae_sha256: str) -> None:
    """The model file; ``bvae_sha256``: the identity (``LoadedBVAE.sha256``) of the block VAE whose codes it
    was trained on, which ``check_pair`` holds a block VAE to."""
    payload = {"format": MODEL_FORMAT, "config": json.dumps(model.config.as_dict()), "state": model.state_dict(),
               "meta": json.dumps(meta), "bank_s": torch.from_numpy(bank.s),
               "bank_q": torch.from_numpy(bank.q.astype(np.int16)), "bvae_sha256": bvae_sha256}
    save_payload(path, payload)


def load_gmae(path: str, bvae: Optional[LoadedBVAE] = None, bvae_path: str = "the block VAE") -> GMAE:
    """The GMAE of a model file, with ``meta`` (training record), ``bank`` (the training blocks' codes) and
    ``bvae_sha256`` (the block VAE it was trained on, None in files made by 0.9.4 and earlier); with ``bvae``, refused
    unless that is the block VAE (``check_pair``). A broken file (a missing part, a config that is not JSON
    or has an unknown key, weights that do not fit or are not finite) is an InputError."""
    what = "GMAE"
    payload = load_payload(path, MODEL_FORMAT, what)
    if "bank_s" not in payload or "bank_q" not in payload:
        if "config" in payload and "state" in payload:
            raise InputError(f"{path}: a GMAE file without its code bank (made by an older version): train it again")
    require(payload, {"config": str, "state": dict, "meta": str, "bank_s": torch.Tensor, "bank_q": torch.Tensor},
            path, what)
    config = config_from(GMAEConfig, payload, "config", path, what)
    centres = payload["state"].get("centres")
    if centres is None or centres.ndim != 2 or tuple(centres.shape) != (config.dims, config.levels):
        raise InputError(f"{path}: a broken {what} model file: its DIM-Q centres do not fit its config "
                         f"({config.dims} x {config.levels})")
    model = build_model(lambda: GMAE(config, centres), path, what)
    load_state(model, payload["state"], path)
    model.meta = json_text(payload, "meta", path, what)
    bank_s, bank_q = payload["bank_s"].numpy(), payload["bank_q"].numpy().astype(np.int64)
    if bank_s.ndim != 2 or bank_s.shape[1] != config.features or bank_q.shape != (len(bank_s), config.dims) or \
            (bank_q.size and (bank_q.min() < 0 or bank_q.max() >= config.levels)):
        raise InputError(f"{path}: a broken {what} model file: its code bank {tuple(bank_s.shape)}, "
                         f"{tuple(bank_q.shape)} does not fit its config ({config.dims} codes of {config.levels} bins)")
    model.bank = CodeBank(bank_s, bank_q)
    record = payload.get("bvae_sha256")
    if record is not None and not isinstance(record, str):
        raise InputError(f"{path}: a broken {what} model file: its bvae_sha256 is no text")
    model.bvae_sha256 = record
    if bvae is not None:
        check_pair(model, bvae, path, bvae_path)
    return model


def check_pair(gmae: GMAE, bvae: LoadedBVAE, gmae_path: str = "the GMAE", bvae_path: str = "the block VAE") -> None:
    """Refuse a GMAE and a block VAE that do not belong together: the GMAE predicts the DIM-Q codes of the
    block VAE it was trained on (its file records that one's ``sha256``), which another block VAE decodes
    into other layouts (or cannot: other dimensions or bins)."""
    record = getattr(gmae, "bvae_sha256", None)
    if record is None:
        raise InputError(f"{gmae_path}: the GMAE file does not record which block VAE made its codes (made by 0.9.4 or "
                         f"earlier): train it again with train-gmae on {bvae_path}")
    if record != bvae.sha256():
        raise InputError(f"{gmae_path} was trained on the codes of another block VAE than {bvae_path} (block VAE "
                         f"{record[:12]}..., given {bvae.sha256()[:12]}...): give the block VAE it was trained on "
                         f"(--bvae), or train a GMAE on this one")


def validation_batches(cities: Sequence[CityCodes], train: GMAETrainConfig, ranks: Ranks = Ranks()) -> List[Dict]:
    """The fixed validation batches of a training: communities of the validation cells, 55 % masked, drawn
    from the seed (and the rank), so every run of one seed on the same cities scores on the same ones."""
    rng = np.random.default_rng(train.seed + 1 if not ranks.distributed else [train.seed + 1, ranks.rank])
    batch = max(1, round(train.batch / ranks.world))
    return [batch_of_communities(cities, rng, batch, train.radius_m, VAL, fixed_ratio=0.55) for _ in range(4)]


def batches_loss(model: GMAE, batches: Sequence[Dict]) -> float:
    """The mean masked cross-entropy of ``model`` (in evaluation mode) over ``batches``."""
    model.train(False)
    with torch.no_grad():
        return float(np.mean([float(masked_loss(model, b)) for b in batches]))


@deterministic_ops()
def train_gmae(cities: List[CityCodes], bvae: LoadedBVAE, output: str, config: Optional[GMAEConfig] = None,
               train: GMAETrainConfig = GMAETrainConfig(), progress: ProgressCallback = silent,
               log: Optional[TextIO] = None, checkpoint: Optional[str] = None, resume: bool = False,
               ranks: Ranks = Ranks(), names: Optional[List[str]] = None) -> Dict:
    """Train on communities of the training cells; keep the weights of the best validation loss.

    A checkpoint (model, optimiser, schedule, both random states, history) is written at every evaluation;
    ``resume`` continues from it and ends with the same model as an uninterrupted run. Under torchrun
    (``ranks``) ``cities`` is this rank's shard (``names``: every rank's cities, for the model card): each
    rank draws ``batch / world`` communities a step and the gradients are combined (``engine.distributed``).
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
    local_train = sum(int((c.has_code & (c.split == TRAIN)).sum()) for c in cities)
    weight = local_train / max(total(local_train, ranks), 1.0)   # this rank's share of each step
    batch = max(1, round(train.batch / ranks.world))
    local_val = sum(int((c.has_code & (c.split == VAL)).sum()) for c in cities)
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
