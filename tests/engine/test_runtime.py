"""Process settings: torch's inference threads and the paused garbage collector."""

import gc
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from engine.common.runtime import INFERENCE_THREADS, collector_paused


def test_the_collector_is_paused_inside_and_restored_after():
    @collector_paused()
    def inside(fail: bool) -> bool:
        if fail:
            raise ValueError("boom")
        return gc.isenabled()

    assert gc.isenabled()
    assert inside(False) is False and gc.isenabled()
    with pytest.raises(ValueError):
        inside(True)
    assert gc.isenabled()                                  # resumed after an error too
    gc.disable()
    try:
        assert inside(False) is False and not gc.isenabled()   # left off when it was off
    finally:
        gc.enable()
    seen = []                                                  # another thread (a QGIS task): left running
    worker = threading.Thread(target=lambda: seen.append(inside(False)))
    worker.start()
    worker.join()
    assert seen == [True] and gc.isenabled()


def test_use_threads_sets_one_torch_thread_by_default():
    """``use_threads()``, which the model commands call, sets torch's threads to ``INFERENCE_THREADS`` (the
    BLAS runs the matrix products on every core by itself); in a fresh process set to two before."""
    code = ("import sys, torch; from engine.common.runtime import use_threads; torch.set_num_threads(2); "
            "n = use_threads(); print(n, torch.get_num_threads())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[2]).stdout.split()
    assert out == [str(INFERENCE_THREADS), str(INFERENCE_THREADS)] and INFERENCE_THREADS == 1
