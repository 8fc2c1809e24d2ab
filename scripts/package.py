"""Build dist/coho_qgis-<version>.zip: the plugin folder with the engine, resources, metadata and LICENSE.

The repository links ``coho_qgis/engine``, ``coho_qgis/resources``, ``metadata.txt`` and ``LICENSE`` to the
top-level copies; the zip holds real files (links followed), no ``__pycache__`` and no compiled files.
"""

from __future__ import annotations

import configparser
import os
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = "coho_qgis"
SKIP_DIRS = {"__pycache__", ".pytest_cache"}
SKIP_SUFFIXES = {".pyc", ".pyo", ".so", ".dll", ".exe"}


def version() -> str:
    meta = configparser.ConfigParser()
    meta.read(ROOT / "metadata.txt")
    return meta["general"]["version"]


def plugin_files():
    for folder, dirs, files in os.walk(ROOT / PLUGIN, followlinks=True):
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.startswith("."))
        for name in sorted(files):
            path = Path(folder) / name
            if path.suffix in SKIP_SUFFIXES or name.startswith("."):
                continue
            yield path, Path(PLUGIN) / path.relative_to(ROOT / PLUGIN)


def build(out_dir: Path = ROOT / "dist") -> Path:
    out_dir.mkdir(exist_ok=True)
    target = out_dir / f"{PLUGIN}-{version()}.zip"
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for path, name in plugin_files():
            archive.write(path, str(name))
    return target


if __name__ == "__main__":
    built = build()
    print(f"{built} ({built.stat().st_size / 1e6:.2f} MB)")
    sys.exit(0)
