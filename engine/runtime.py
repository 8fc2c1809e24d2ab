"""How many CPU threads torch uses: set deliberately.

Debian's torch hands its matrix products to the system BLAS (OpenBLAS, pthread build), which runs them on
every core with threads of its own, whatever torch's thread count; torch's own OpenMP threads serve only
its other kernels (softmax, gathers, sums). On the project's 2 cores more than one OpenMP thread made
inference slower, not faster: the two kinds of threads compete for the same cores right after each matrix
product (the GMAE's twelve steps on Wuhan 5.1 -> 3.8 s with one, the BVAE encoding 1,000 Queens blocks
0.61 -> 0.58 s; docs/performance.md). So inference runs torch on one thread by default."""

from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Iterator, Optional


def available_cores() -> int:
    """The cores this process may run on (its affinity mask, e.g. a container's share)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:              # not on Linux
        return max(1, os.cpu_count() or 1)


#: torch's intra-op threads for inference (the matrix products still use every core, through the BLAS)
INFERENCE_THREADS = 1


def use_threads(threads: Optional[int] = None) -> int:
    """Set torch's intra-op threads to ``threads`` (default ``INFERENCE_THREADS``); returns the number set."""
    import torch
    count = max(1, threads if threads else INFERENCE_THREADS)
    torch.set_num_threads(count)
    return count


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """torch's intra-op threads set to ``count`` inside the block and restored after it."""
    import torch
    before = torch.get_num_threads()
    torch.set_num_threads(max(1, count))
    try:
        yield
    finally:
        torch.set_num_threads(before)
