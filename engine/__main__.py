"""``python3 -m engine``: the command line. SIGINT and SIGTERM are caught from the first line on, so that an
interrupt during start-up (the imports) also ends with one ``error:`` line and exit 130 / 143."""

import signal
import sys

from .files import Interrupted, raise_interrupted

signal.signal(signal.SIGINT, raise_interrupted)
signal.signal(signal.SIGTERM, raise_interrupted)
try:
    from .cli import main
except KeyboardInterrupt as interrupt:
    signum = interrupt.signum if isinstance(interrupt, Interrupted) else signal.SIGINT
    print(f"error: interrupted by {signal.Signals(signum).name} while starting; nothing was written", file=sys.stderr)
    raise SystemExit(128 + signum)

raise SystemExit(main())
