"""Training the GMAE on communities (500 m subgraphs) of every training city, and its model file.

A city's codes: every block the BVAE learns from (occupied or known empty, not cut by the data extent) has
q_i, the DIM-Q bins of its BVAE mu; other blocks (unknown, at the edge) are context only, always masked and
never a target. The spatial split of the BVAE (whole 1 km cells) decides which blocks are training targets.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional, Sequence, TextIO

import numpy as np
import torch

from .adjacency import community
from .bvae_data import TRAIN, VAL, encode_graphs, split_of
from .citygraph import CityGraph
from .errors import InputError
from .model_file import load_payload, load_state, save_payload
from .gmae import GMAE, GMAEConfig, mask_ratio, shape_inputs
from .graph_layers import TableNeighbours, neighbour_table
from .progress import ProgressCallback, silent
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


def city_codes(graph: CityGraph, bvae: LoadedBVAE, seed: int = 0) -> CityCodes:
    """q_i of every block the BVAE can encode; the rest marked as having no code."""
    arrays = encode_graphs([graph], bvae.codec, seed=seed)
    index = np.arange(len(arrays))
    mu, _ = encode_all(bvae.model, arrays, index, bvae.norm, bvae.codec)
    q = np.full((graph.n_blocks, mu.shape[1]), -1, dtype=np.int64)
    chosen = arrays.block.astype(int)
    q[chosen] = bvae.dimq.quantise(mu)
    has_code = np.zeros(graph.n_blocks, dtype=bool)
    has_code[chosen] = True
    return CityCodes(graph.name, q, has_code, split_of(graph.name, graph.centroids, seed),
                     shape_inputs(graph.features), graph.centroids, graph.edges)


def batch_of_communities(cities: Sequence[CityCodes], rng: np.random.Generator, size: int, radius_m: float,
                         split: int = TRAIN, fixed_ratio: Optional[float] = None) -> Dict[str, torch.Tensor]:
    """``size`` communities around random target blocks, concatenated into one graph, with their masks."""
    weights = np.array([(c.has_code & (c.split == split)).sum() for c in cities], dtype=float)
    if weights.sum() == 0:
        raise InputError("no block with a code in the requested split")
    qs, masked, targets, s, edges, centres_xy = [], [], [], [], [], []
    offset = 0
    for _ in range(size):
        city = cities[rng.choice(len(cities), p=weights / weights.sum())]
        candidates = np.flatnonzero(city.has_code & (city.split == split))
        nodes = community(city.centroids, int(rng.choice(candidates)), radius_m)
        local = {int(n): k for k, n in enumerate(nodes)}
        sub = [(local[int(i)] + offset, local[int(j)] + offset) for i, j in city.edges
               if int(i) in local and int(j) in local]
        target = city.has_code[nodes] & (city.split[nodes] == split)
        ratio = fixed_ratio if fixed_ratio is not None else mask_ratio(rng)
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
    seed: int = 0
    threads: int = 2
    eval_every: int = 200


def save_gmae(path: str, model: GMAE, meta: Dict) -> None:
    payload = {"format": MODEL_FORMAT, "config": json.dumps(model.config.as_dict()), "state": model.state_dict(),
               "meta": json.dumps(meta)}
    save_payload(path, payload)


def load_gmae(path: str) -> GMAE:
    payload = load_payload(path, MODEL_FORMAT, "GMAE")
    config = GMAEConfig(**json.loads(payload["config"]))
    model = GMAE(config, payload["state"]["centres"])
    load_state(model, payload["state"], path)
    model.meta = json.loads(payload["meta"])
    return model


def train_gmae(cities: List[CityCodes], bvae: LoadedBVAE, output: str, config: Optional[GMAEConfig] = None,
               train: GMAETrainConfig = GMAETrainConfig(), progress: ProgressCallback = silent,
               log: Optional[TextIO] = None) -> Dict:
    torch.manual_seed(train.seed)
    torch.set_num_threads(max(1, train.threads))
    rng = np.random.default_rng(train.seed)
    config = config or GMAEConfig(dims=bvae.dimq.centres.shape[0], levels=bvae.dimq.levels)
    model = GMAE(config, torch.from_numpy(bvae.dimq.centres))
    optimiser = torch.optim.AdamW(model.parameters(), lr=train.lr, weight_decay=1e-5)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=train.lr, total_steps=train.steps)
    val_rng = np.random.default_rng(train.seed + 1)
    has_val = any((c.has_code & (c.split == VAL)).any() for c in cities)
    val_batches = [batch_of_communities(cities, val_rng, train.batch, train.radius_m, VAL, fixed_ratio=0.55)
                   for _ in range(4)] if has_val else []
    history, best, best_state, started, running = [], float("inf"), None, time.monotonic(), 0.0
    for step in range(1, train.steps + 1):
        model.train()
        loss = masked_loss(model, batch_of_communities(cities, rng, train.batch, train.radius_m))
        optimiser.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimiser.step()
        schedule.step()
        running += float(loss)
        progress(step / train.steps, f"step {step}/{train.steps} loss {float(loss):.3f}")
        if step % train.eval_every == 0 or step == train.steps:
            model.train(False)
            with torch.no_grad():
                val = float(np.mean([float(masked_loss(model, b)) for b in val_batches])) if val_batches else running
            record = {"step": step, "seconds": round(time.monotonic() - started, 1),
                      "train_ce": running / train.eval_every, "val_ce": val}
            running = 0.0
            history.append(record)
            if log is not None:
                log.write(json.dumps(record) + "\n")
                log.flush()
            if val < best:
                best, best_state = val, {k: v.clone() for k, v in model.state_dict().items()}
    if best_state is not None:
        model.load_state_dict(best_state)
    meta = {"cities": [c.name for c in cities], "train": asdict(train), "history": history, "best_val_ce": best,
            "seconds": round(time.monotonic() - started, 1)}
    save_gmae(output, model, meta)
    return meta
