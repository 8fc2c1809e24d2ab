"""Which Debian package provides each Python module the tools need, for messages instead of tracebacks."""

from __future__ import annotations

import importlib
from typing import Iterable

DEBIAN_PACKAGE = {
    "shapely": "python3-shapely",
    "numpy": "python3-numpy",
    "osgeo": "python3-gdal",
    "torch": "python3-torch",
    "sklearn": "python3-sklearn",
    "xgboost": "python3-xgboost",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
}


class MissingDependency(ImportError):
    """A module the tool needs is not installed; the message says which package to install."""


def require(modules: Iterable[str]) -> None:
    """Import each module or raise MissingDependency naming the package(s) to install."""
    missing = []
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    if missing:
        packages = " ".join(DEBIAN_PACKAGE.get(m, m) for m in missing)
        raise MissingDependency(
            f"COHO needs the Python module(s) {', '.join(missing)}. On Debian / Ubuntu install them with: "
            f"sudo apt install {packages}")
