"""Waiting, in a test, for a dock run's end to reach the dock."""

import time


def until_run_ended(dock, seconds: float = 30.0) -> None:
    """Process events until the dock's Run button is enabled again (its task's end delivered to the dock);
    fails after ``seconds``. A finished task's signals reach the dock through the event loop."""
    from qgis.PyQt.QtCore import QCoreApplication
    end = time.monotonic() + seconds
    while not dock.run_button.isEnabled() and time.monotonic() < end:
        QCoreApplication.processEvents()
        time.sleep(0.01)
    QCoreApplication.processEvents()
    assert dock.run_button.isEnabled(), f"the run's end did not reach the dock in {seconds:g} s"
