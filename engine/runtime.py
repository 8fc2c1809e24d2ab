"""How many CPU threads torch uses: set deliberately (Debian's torch starts with one)."""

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


def use_threads(threads: Optional[int] = None) -> int:
    """Set torch's intra-op threads to ``threads`` (default: every available core); returns the number set."""
    import torch
    count = max(1, threads if threads else available_cores())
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
