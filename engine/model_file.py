"""Model files: a ``torch.save`` of tensors and text, written atomically, read with ``weights_only=True``.

torch 1.13's ``weights_only`` loader reads tensors, strings and ints but not Python floats, so every
non-tensor value (configs, metadata) travels as JSON text. Reading names the problem of a missing, corrupt
or foreign file instead of raising torch's own errors.
"""

from __future__ import annotations

import os
from typing import Dict

import torch

from .errors import InputError


def save_payload(path: str, payload: Dict) -> None:
    torch.save(payload, path + ".partial")
    os.replace(path + ".partial", path)


def load_payload(path: str, model_format: str, what: str) -> Dict:
    """The payload of a model file of ``model_format`` (``what`` names the model kind in messages)."""
    if not os.path.exists(path):
        raise InputError(f"{path}: no such model file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many kinds for a corrupt file
        raise InputError(f"{path}: not a readable model file ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or payload.get("format") != model_format:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise InputError(f"{path}: not a COHO {what} model (format {found!r}, expected {model_format!r})")
    return payload


def load_state(model: torch.nn.Module, state: Dict, path: str) -> None:
    try:
        model.load_state_dict(state)
    except RuntimeError as err:
        raise InputError(f"{path}: the weights do not fit the model the file describes ({err})") from err
    model.train(False)
