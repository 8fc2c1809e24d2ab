"""Native Python modules and QGIS's task threads: why COHO imports torch on the main thread.

The crash this prevents (issue 23): in a QGIS window the second COHO run from the dock died in torch
(``Fatal Python error: take_gil: PyMUTEX_LOCK(gil->mutex) failed``, ``double free or corruption``, a
segfault) or hung for good. Its cause is pybind11 (torch and scipy's ``_distance_pybind`` /
``pypocketfft`` are pybind11 modules, sharing one ``__pybind11_internals_v4_...`` record). When the first
of them is imported, pybind11 stores the importing thread's Python thread state in a thread-local slot of
its internals (pybind11 issue #2888) and trusts it from then on: its ``gil_scoped_acquire`` on that
thread restores that state instead of asking Python for the current one.

A QgsTask runs in a ``QThreadPool`` thread. sip enters Python there with ``PyGILState_Ensure`` (a new
thread state) and leaves with ``PyGILState_Release`` (that thread state is freed), so the state pybind11
kept from the first run's ``import torch`` dangles as soon as the run ends. The pool keeps its OS thread
and gives it the next task; that run gets a new thread state at another address, and the first
``gil_scoped_acquire`` in torch (here inside ``torch.randn`` of ``BVAE.__init__``, the first torch call of
a run) takes the GIL with the freed one: a corrupt mutex, a double free, or a wait that never ends. A run on another
pool thread, or one whose new thread state happened to get the freed one's address, went through, so it
struck often but not always. Importing torch on the main thread first (whose thread state lives as long
as QGIS) removed it; the dock's plain-feedback variant most likely only changed the allocations on the
task thread (the Python subclass's overrides, called from C++ there, make and free thread states of
their own). Measured in a real QGIS 3.22 window under Xvfb, printing each run's thread and thread
state: every later run on the thread that had first imported torch, with a new thread state, crashed
or hung; with the import on the main thread, or that thread's state pinned, six runs in a row passed.

The fix: every COHO algorithm imports the native modules it needs in ``prepareAlgorithm``, which QGIS
calls on the thread that creates the run (the main thread for the dock, the Toolbox, batch runs,
``processing.run`` and ``qgis_process``), so pybind11 keeps the main thread's state. Where the first
import would still happen in a worker thread (a COHO tool inside a model, whose children are prepared
in the model's thread), ``load_native_modules`` first pins that thread's state (one more
``PyGILState_Ensure``, never released), so the state pybind11 keeps is never freed (one thread state
kept for the life of QGIS). pybind11 stopped keeping that pointer in 2025 (PR #5870); Debian 12's torch
1.13 is built with an older one.

Importing torch on the main thread froze the window for 2-4 s on the first run. So the dock, once shown,
imports the modules ahead (``preload``) on a thread of COHO's own that then waits for the life of QGIS:
its thread state is never freed either, and a run's ``load_native_modules`` waits for a module being
imported there. Runs from the Toolbox, batches and ``qgis_process`` without the dock import on the main
thread as before.
"""

from __future__ import annotations

import builtins
import contextlib
import ctypes
import importlib
import sys
import threading
from typing import Dict, Iterable

#: what building a city graph imports: scipy.spatial (the stray rule's cKDTree, a pybind11 module); without it
#: Build city graph imported it on its task thread, and a later Complete layout from the dock crashed QGIS
GRAPH_MODULES = ("scipy.spatial",)
#: what the layout tools (complete, generate, style, probe) import: torch and scipy's pybind11 modules
LAYOUT_MODULES = ("torch", "scipy.spatial", "sklearn")
#: what the prediction of missing heights imports (xgboost: a ctypes library, imported here with the rest)
HEIGHT_MODULES = ("xgboost",)
#: what Evaluate layout imports (scipy.fft and scipy.spatial hold pybind11 modules; matplotlib for the figure)
EVALUATE_MODULES = ("scipy.spatial", "scipy.fft", "matplotlib")
#: what the dock imports ahead, as soon as it is first shown (``preload``), in this order
PRELOAD_MODULES = tuple(dict.fromkeys(GRAPH_MODULES + LAYOUT_MODULES + HEIGHT_MODULES))
#: how long a run waits for a module being imported ahead before it imports it itself
PRELOAD_WAIT_S = 60.0

_pinned = set()
#: the modules being imported ahead, each with the event set once it is imported (or has failed)
_ahead: Dict[str, threading.Event] = {}


def on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def pybind11_loaded() -> bool:
    """Whether some pybind11 module has made its internals (and so chosen the thread state it keeps)."""
    return any(name.startswith("__pybind11_internals_") for name in vars(builtins))


def pin_thread_state() -> None:
    """Keep this (non-main) thread's Python thread state alive after sip's ``PyGILState_Release``."""
    ident = threading.get_ident()
    if ident not in _pinned:
        ctypes.pythonapi.PyGILState_Ensure()      # with the GIL held: a count, released by no one
        _pinned.add(ident)


def preload(names: Iterable[str] = PRELOAD_MODULES) -> None:
    """Import ``names`` ahead on a thread of COHO's own that then waits for the life of QGIS, so that the
    dock's first run does not import torch on the main thread (2-4 s with the window frozen). That thread's
    Python thread state is never freed, so the one pybind11 keeps from the first import stays valid, as the
    main thread's does (the module's docstring); task threads never import these modules first. A failed
    import is left for the run's own import to report."""
    names = [n for n in names if n not in sys.modules]
    if _ahead or not names:
        return
    _ahead.update((name, threading.Event()) for name in names)

    def work() -> None:
        for name in names:
            with contextlib.suppress(Exception):      # the run's own import says what is wrong
                importlib.import_module(name)
            _ahead[name].set()
        threading.Event().wait()              # live on: pybind11 may hold this thread's state

    threading.Thread(target=work, name="coho-imports", daemon=True).start()


def load_native_modules(names: Iterable[str]) -> None:
    """Import ``names`` now (a module that ``preload`` is importing ahead: once that is done, as two threads
    importing one module at once could see it half made); off the main thread, pin this thread's state
    first if no pybind11 module is loaded yet (see the module's docstring). An ImportError goes to the
    caller."""
    names = list(names)
    for name in names:                        # a module is in sys.modules while it is still being made
        if name in _ahead:
            _ahead[name].wait(PRELOAD_WAIT_S)
    names = [n for n in names if n not in sys.modules]
    if not names:
        return
    if not on_main_thread() and not pybind11_loaded():
        pin_thread_state()
    for name in names:
        importlib.import_module(name)
