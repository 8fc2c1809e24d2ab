"""Ctrl-C in ``qgis_process`` before its run has begun: noted, so that the run refuses to start.

qgis_process turns SIGINT into ``feedback.cancel()`` (its ``UnixSignalWatcher``) only from just before the
algorithm runs; an earlier Ctrl-C meets Python's default handler, whose KeyboardInterrupt lands in
whatever Python code runs then (a plugin being imported, a parameter being checked) and may be swallowed
there, after which the run went on and reported success. From the moment the COHO provider loads in
qgis_process (``watch``, from ``CohoPlugin.initProcessing``) a SIGINT is only noted, and every COHO
algorithm's ``prepareAlgorithm`` refuses to run after one (``interrupted``). A Ctrl-C before that is
QGIS's own start-up. The QGIS desktop application is left alone.
"""

from __future__ import annotations

import signal
import threading

INTERRUPTED = "Interrupted (Ctrl-C) before the run began: nothing was written"

_state = {"watching": False, "interrupted": False}


def _note(signum, frame) -> None:
    _state["interrupted"] = True


def watch() -> None:
    """In qgis_process's main thread, note SIGINT instead of raising KeyboardInterrupt."""
    from qgis.core import QgsApplication
    app = QgsApplication.instance()
    if (_state["watching"] or app is None or app.platform() != "qgis_process"
            or threading.current_thread() is not threading.main_thread()):
        return
    signal.signal(signal.SIGINT, _note)
    _state["watching"] = True


def interrupted() -> bool:
    return _state["interrupted"]
