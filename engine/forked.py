"""Independent parts of a job run side by side in forked processes, their results sent back as arrays.

``forked_map(work, parts)`` runs ``work(parts[0])`` in this process and every other part in a child forked
from it, so the children see this process's data without copying it. Each result is a dict of numpy
arrays; a child writes it to a temporary ``.npz`` that this process reads with ``allow_pickle=False`` (no
pickle anywhere). Where ``os.fork`` is missing, or with one part, the parts run one after the other here.
The caller decides what is safe to fork: the QGIS plugin never does (its algorithms run in QGIS's own
process), the command line does for generation (``generate --workers``).
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import traceback
from typing import Callable, Dict, List, Sequence, TypeVar

import numpy as np

Part = TypeVar("Part")
Arrays = Dict[str, np.ndarray]


def forked_map(work: Callable[[Part], Arrays], parts: Sequence[Part]) -> List[Arrays]:
    """``[work(p) for p in parts]``, the parts after the first each in a forked child process."""
    if len(parts) <= 1 or not hasattr(os, "fork"):
        return [work(part) for part in parts]
    with tempfile.TemporaryDirectory(prefix="coho-parts-") as folder:
        children = []
        sys.stdout.flush()
        sys.stderr.flush()
        for k, part in enumerate(parts[1:], 1):
            path = os.path.join(folder, f"part{k}.npz")
            pid = os.fork()
            if pid == 0:                                   # the child: its part, its file, and out
                status = 1
                try:
                    np.savez(path, **work(part))
                    status = 0
                except BaseException:                      # reported here, raised by the parent below
                    traceback.print_exc()
                finally:
                    os._exit(status)
            children.append((pid, path))
        try:
            results = [work(parts[0])]
        except BaseException:
            for pid, _ in children:
                os.kill(pid, signal.SIGTERM)
                os.waitpid(pid, 0)
            raise
        failed = []
        for k, (pid, path) in enumerate(children, 1):
            _, status = os.waitpid(pid, 0)
            if not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0 or not os.path.exists(path):
                failed.append(k)
                continue
            with np.load(path, allow_pickle=False) as data:
                results.append({name: data[name] for name in data.files})
        if failed:
            raise RuntimeError(f"worker process(es) for part(s) {failed} failed (their error is printed above)")
    return results
