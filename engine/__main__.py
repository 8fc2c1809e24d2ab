"""``python3 -m engine``: the command line."""

from .cli import main

raise SystemExit(main())
