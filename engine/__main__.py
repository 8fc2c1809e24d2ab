"""``python3 -m engine``: the command line. SIGINT and SIGTERM are caught from the first line on, so that an
interrupt during start-up (the imports) also ends with one ``error:`` line and exit 130 / 143; one whose
``Interrupted`` Python swallowed in a finaliser says nothing there and is acted on from its pending record."""

import signal
import sys

from .common.files import (end_run, interrupt_behind, quiet_swallowed_interrupts, raise_if_interrupted,
                           raise_interrupted)

signal.signal(signal.SIGINT, raise_interrupted)
signal.signal(signal.SIGTERM, raise_interrupted)
sys.unraisablehook = quiet_swallowed_interrupts
try:
    from .cli import main
    raise_if_interrupted()                # one swallowed during the imports
except BaseException as failure:          # an interrupt, or one that Python wrapped (``interrupt_behind``)
    signum = interrupt_behind(failure)
    if signum is None:
        raise
    end_run()                             # a second signal is only kept
    print(f"error: interrupted by {signal.Signals(signum).name} while starting; nothing was written", file=sys.stderr)
    status = 128 + signum
else:
    status = main()
# The result is in. Python's shutdown puts a signal handler written in Python back to the default (the process
# would die of a late SIGTERM, its status unrelated to what it wrote) but leaves "ignore" alone.
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
raise SystemExit(status)
