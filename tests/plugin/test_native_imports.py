"""``coho_qgis.threads``: the dock's imports ahead, on a thread of their own, and a run's wait for them."""

import subprocess
import sys

from tests.conftest import ROOT

#: run in a fresh interpreter, so that the modules are not imported yet (``colorsys`` and ``wave`` stand for
#: torch and scipy: plain modules no test imports)
SCRIPT = """
import sys, threading, time
sys.path.insert(0, {root!r})
from coho_qgis import threads
assert "colorsys" not in sys.modules and "wave" not in sys.modules
threads.preload(("colorsys", "wave", "no_such_module_anywhere"))
threads.load_native_modules(("wave",))          # waits for the import ahead, then has nothing left to do
assert "wave" in sys.modules
workers = [t for t in threading.enumerate() if t.name == "coho-imports"]
assert len(workers) == 1 and workers[0].daemon
threads.preload(("colorsys",))                   # once only
time.sleep(0.2)
assert len([t for t in threading.enumerate() if t.name == "coho-imports"]) == 1
assert workers[0].is_alive()                     # lives on: pybind11 may keep its thread state
try:                                             # a module that failed ahead fails in the run's own import
    threads.load_native_modules(("no_such_module_anywhere",))
except ImportError:
    print("ok")
"""


def test_modules_imported_ahead_on_a_thread_that_lives_on_and_a_run_waits_for_them():
    done = subprocess.run([sys.executable, "-c", SCRIPT.format(root=str(ROOT))], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stdout + done.stderr
