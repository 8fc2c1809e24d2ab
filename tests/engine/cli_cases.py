"""Running the command line as a user does, and checking what a refused run must leave: one ``error:`` line,
exit 2, no traceback, every input byte for byte as it was, nothing at or beside the destination."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Dict, Iterable, Optional, Sequence

from tests.conftest import ROOT, digest

TEMP_MARK = ".coho-tmp-"


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "engine", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def digests(paths: Iterable[os.PathLike]) -> Dict[str, str]:
    return {str(p): digest(str(p)) for p in paths if Path(p).is_file()}


def temporaries(folder: os.PathLike) -> list:
    """The temporary files a writer left in ``folder``."""
    return sorted(name for name in os.listdir(folder) if TEMP_MARK in name)


def assert_one_error_line(result: subprocess.CompletedProcess, status: int = 2, match: Optional[str] = None) -> str:
    lines = [line for line in result.stderr.splitlines() if line.strip() and not line.startswith("\r")
             and not line.startswith("QStandardPaths")]
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == status, (result.returncode, result.stderr)
    errors = [line for line in lines if line.startswith("error:")]
    assert len(errors) == 1, result.stderr
    if match is not None:
        assert match in errors[0], errors[0]
    return errors[0]


def assert_refused(args: Sequence[str], inputs: Iterable[os.PathLike], destinations: Iterable[os.PathLike] = (),
                   match: Optional[str] = None, status: int = 2) -> str:
    """Run ``args``: refused with one error line, ``inputs`` unchanged, no new ``destinations`` nor any
    temporary file beside them."""
    inputs = list(inputs)
    before = digests(inputs)
    fresh = [Path(d) for d in destinations if not Path(d).exists()]
    result = run_cli(*args)
    line = assert_one_error_line(result, status, match)
    assert digests(inputs) == before, "an input changed"
    for destination in fresh:
        assert not destination.exists(), f"{destination} was written"
    for folder in {Path(d).parent for d in list(destinations) + inputs if Path(d).parent.is_dir()}:
        assert not temporaries(folder), temporaries(folder)
    return line
