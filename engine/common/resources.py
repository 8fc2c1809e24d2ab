"""Where the shipped models live: ``resources/models`` beside the engine package (in the repository and in
the plugin zip alike, where the engine sits in ``coho_qgis/`` next to ``coho_qgis/resources``)."""

from __future__ import annotations

import os

#: engine/common/resources.py -> the folder that holds engine/ (the repository, or the plugin folder)
_HOME = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODELS_DIR = os.path.join(_HOME, "resources", "models")


def shipped_model(name: str) -> str:
    """Path of a shipped model file, e.g. ``shipped_model("bvae.pt")``."""
    return os.path.join(MODELS_DIR, name)
