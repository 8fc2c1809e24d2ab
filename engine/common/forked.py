"""Independent parts of a job run side by side in forked processes, their results sent back as arrays.

``forked_map(work, parts)`` runs ``work(parts[0])`` in this process and every other part in a child forked
from it, so the children start from this process's data without copying it (pages are shared until either
side writes to them). Each result is a dict of numeric numpy arrays; a child writes it to a temporary
``.npz`` that this process reads with ``allow_pickle=False`` (no pickle anywhere). A child runs torch on one
thread: this torch's OpenMP does not survive a fork, and a parallel region in the child would hang.

Only on Linux (elsewhere, e.g. macOS, forking after torch has started is unsafe) and from the main thread;
otherwise, or with one part, the parts run one after the other here. The QGIS plugin never asks for more
than one part: QGIS's process holds Qt's threads (a test checks that it passes no ``workers``).
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import tempfile
import threading
import traceback
from typing import Callable, Dict, List, Sequence, TypeVar

import numpy as np

from .files import Interrupted

Part = TypeVar("Part")
Arrays = Dict[str, np.ndarray]


class WorkerError(RuntimeError):
    """A worker process failed or was killed."""


def can_fork() -> bool:
    """Whether ``forked_map`` forks here: on Linux, from the main thread."""
    return (sys.platform.startswith("linux") and hasattr(os, "fork")
            and threading.current_thread() is threading.main_thread())


def forked_map(work: Callable[[Part], Arrays], parts: Sequence[Part]) -> List[Arrays]:
    """``[work(p) for p in parts]``, the parts after the first each in a forked child process."""
    if len(parts) <= 1 or not can_fork():
        return [work(part) for part in parts]
    with tempfile.TemporaryDirectory(prefix="coho-parts-") as folder:
        children: List[int] = []
        paths = [os.path.join(folder, f"part{k}.npz") for k in range(1, len(parts))]
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)      # so that the children are reaped
        try:
            gc.freeze()              # objects that exist now stay untouched by the collector: pages stay shared
            try:
                for part, path in zip(parts[1:], paths):
                    sys.stdout.flush()
                    sys.stderr.flush()
                    pid = os.fork()
                    if pid == 0:
                        _child(work, part, path)                          # never returns
                    children.append(pid)
            finally:
                gc.unfreeze()
            results = [work(parts[0])]
            failures = []
            for k, pid in enumerate(children, 1):
                _, status = os.waitpid(pid, 0)
                children[k - 1] = 0
                code = os.waitstatus_to_exitcode(status)
                if code < 0:
                    failures.append(f"part {k} was killed by signal {-code}"
                                    + (" (out of memory? try fewer workers)" if -code == signal.SIGKILL else ""))
                elif code != 0:
                    failures.append(f"part {k} failed (its error is printed above)")
            if failures:
                raise WorkerError("a worker process did not finish: " + "; ".join(failures))
            for path in paths:
                with np.load(path, allow_pickle=False) as data:
                    results.append({name: data[name] for name in data.files})
            return results
        finally:
            signal.signal(signal.SIGTERM, previous)
            for pid in children:
                if pid:
                    _stop(pid)


def _child(work: Callable[[Part], Arrays], part: Part, path: str) -> None:
    """The child's whole life: its part, its file, and out (``os._exit``: none of the parent's cleanup)."""
    status = 1
    try:
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(1)
        result = work(part)
        if any(np.asarray(value).dtype.hasobject for value in result.values()):
            raise TypeError("worker results must be numeric arrays (object arrays would need pickle)")
        np.savez(path, **result)
        status = 0
    except KeyboardInterrupt:
        status = 130
    except BaseException:                  # reported here; the parent raises
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def _stop(pid: int) -> None:
    """End a child that is still running and reap it."""
    try:
        os.kill(pid, signal.SIGTERM)
        os.waitpid(pid, 0)
    except (ProcessLookupError, ChildProcessError):
        pass


def _raise_interrupt(signum, frame) -> None:
    raise Interrupted(signum)
