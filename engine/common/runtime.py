"""Process settings of the heavy stages: torch's CPU threads and Python's garbage collector.

torch's threads are set deliberately. Debian's torch hands its matrix products to the system BLAS
(OpenBLAS, pthread build), which runs them on every core with threads of its own, whatever torch's thread
count; torch's own OpenMP threads serve only its other kernels (sums, gathers, exponentials). On the
project's 2 cores a second OpenMP thread made inference slower, not faster: the two kinds of threads
compete for the same cores after each matrix product (docs/performance.md). So inference runs torch on one
thread by default."""

from __future__ import annotations

import gc
import os
import threading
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


@contextmanager
def deterministic_ops() -> Iterator[None]:
    """torch's deterministic algorithms inside the block (or the decorated function), the setting before
    restored after it. Without them two GMAE trainings of the same seed on two threads ended with different
    weights; the likely cause is the gradient of an index gather with repeated, unsorted indices (as a
    neighbour table's ``x[:, edge_source]`` is), which was summed in the order the threads happened to run."""
    import torch
    before = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(before)


@contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector paused inside the block (or the decorated function), and resumed
    after it if it ran before; only in the main thread (elsewhere, e.g. a QGIS task's thread, the collector
    serves the whole process, its interface included, and is left as it is). A city keeps hundreds of
    thousands of objects alive (shapely geometries, their coordinates), every full collection walks all of
    them, and full collections come more often as that number grows, so their cost grows faster than the
    city: ``prepare`` of Vancouver tiled 10 times spent 1.9 of its 43 s in collections (1.61 s in full
    ones), 0.11 of 4.3 s for one copy. No cycle holding measurable memory is left to collect (``prepare``'s
    peak memory the same with the collector off; docs/performance.md)."""
    paused = threading.current_thread() is threading.main_thread() and gc.isenabled()
    if paused:
        gc.disable()
    try:
        yield
    finally:
        if paused:
            gc.enable()
