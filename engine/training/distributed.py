"""Training on several processes or machines: torchrun, the gloo backend (CPU), cities sharded across ranks.

``torchrun --nproc_per_node N -m engine train-gmae CITY.gpkg ...`` starts N ranks; each reads only its share
of the cities (``shard``), computes the loss of its own communities and the ranks average their gradients,
weighted by their share of the training blocks, so one step sees the same mixture of cities as a single
process does. Rank 0 alone logs, checkpoints and writes the model. Without torchrun's environment
everything here is a no-op for one process.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import List, Sequence, TypeVar

import numpy as np
import torch

T = TypeVar("T")


@dataclass(frozen=True)
class Ranks:
    rank: int = 0
    world: int = 1

    @property
    def main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world > 1


def start() -> Ranks:
    """Join torchrun's process group (gloo) when its environment says so; one process otherwise."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Ranks()
    import torch.distributed as dist
    if not dist.is_initialized():
        dist.init_process_group("gloo")
    return Ranks(dist.get_rank(), dist.get_world_size())


def shard(items: Sequence[T], ranks: Ranks) -> List[T]:
    """This rank's share: every world-th item from its rank on (all of them for one process)."""
    return list(items[ranks.rank::ranks.world])


def total(value: float, ranks: Ranks) -> float:
    """The sum of ``value`` over all ranks."""
    if not ranks.distributed:
        return float(value)
    import torch.distributed as dist
    tensor = torch.tensor([float(value)], dtype=torch.float64)
    dist.all_reduce(tensor)
    return float(tensor[0])


def combine_gradients(model: torch.nn.Module, weight: float, ranks: Ranks) -> None:
    """Replace every gradient by the sum over ranks of ``weight`` x the rank's gradient (weights sum to 1)."""
    if not ranks.distributed:
        return
    import torch.distributed as dist
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    flat = torch.cat([g.reshape(-1) for g in grads]) * weight
    dist.all_reduce(flat)
    offset = 0
    for g in grads:
        g.copy_(flat[offset:offset + g.numel()].view_as(g))
        offset += g.numel()


def gather_rows(array: np.ndarray, ranks: Ranks) -> np.ndarray:
    """The rows of ``array`` from every rank, concatenated in rank order (tensors only, no pickling)."""
    if not ranks.distributed:
        return array
    import torch.distributed as dist
    local = torch.from_numpy(np.ascontiguousarray(array))
    sizes = [torch.zeros(1, dtype=torch.int64) for _ in range(ranks.world)]
    dist.all_gather(sizes, torch.tensor([len(array)], dtype=torch.int64))
    longest = max(int(s) for s in sizes)
    padded = torch.zeros((longest,) + tuple(local.shape[1:]), dtype=local.dtype)
    padded[:len(array)] = local
    parts = [torch.zeros_like(padded) for _ in range(ranks.world)]
    dist.all_gather(parts, padded)
    return torch.cat([p[:int(s)] for p, s in zip(parts, sizes)]).numpy()


def stop(ranks: Ranks) -> None:
    if ranks.distributed:
        import torch.distributed as dist
        dist.barrier()
        dist.destroy_process_group()
