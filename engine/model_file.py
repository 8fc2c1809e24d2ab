"""Model files: a ``torch.save`` of tensors and text, written atomically, read with ``weights_only=True``.

torch 1.13's ``weights_only`` loader reads tensors, strings and ints but not Python floats, so every
non-tensor value (configs, metadata) travels as JSON text. Reading names the problem of a missing, corrupt
or foreign file instead of raising torch's own errors.
"""

from __future__ import annotations

import json
import os
from typing import Dict, List

import torch

from .errors import InputError

CHECKPOINT_FORMAT = "coho-checkpoint/1"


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


def _pack(value, tensors: List[torch.Tensor]):
    if isinstance(value, torch.Tensor):
        tensors.append(value)
        return {"tensor": len(tensors) - 1}
    if isinstance(value, dict):
        # functions (e.g. a scheduler's annealing function) are rebuilt by their owner, not stored
        return {"dict": [[_pack(k, tensors), _pack(v, tensors)] for k, v in value.items() if not callable(v)]}
    if isinstance(value, (list, tuple)):
        return {"tuple" if isinstance(value, tuple) else "list": [_pack(v, tensors) for v in value]}
    return {"value": value}


def _unpack(node, tensors: List[torch.Tensor]):
    if "tensor" in node:
        return tensors[node["tensor"]]
    if "dict" in node:
        return {_unpack(k, tensors): _unpack(v, tensors) for k, v in node["dict"]}
    if "list" in node:
        return [_unpack(v, tensors) for v in node["list"]]
    if "tuple" in node:
        return tuple(_unpack(v, tensors) for v in node["tuple"])
    return node["value"]


def save_checkpoint(path: str, state: Dict) -> None:
    """Any nesting of dicts, lists, tensors and plain values (optimiser states hold floats), written as
    tensors plus JSON text so that ``weights_only`` reads it back; atomically."""
    tensors: List[torch.Tensor] = []
    structure = json.dumps(_pack(state, tensors))
    save_payload(path, {"format": CHECKPOINT_FORMAT, "structure": structure, "tensors": tensors})


def load_checkpoint(path: str) -> Dict:
    payload = load_payload(path, CHECKPOINT_FORMAT, "training checkpoint")
    return _unpack(json.loads(payload["structure"]), payload["tensors"])


def training_state(model: torch.nn.Module, optimiser, schedule) -> Dict:
    """What a checkpoint needs of the training objects, torch's random state included."""
    return {"model": model.state_dict(), "optimiser": optimiser.state_dict(), "schedule": schedule.state_dict(),
            "torch_rng": torch.get_rng_state()}


def restore_training(state: Dict, model: torch.nn.Module, optimiser, schedule) -> None:
    """The inverse of ``training_state``."""
    model.load_state_dict(state["model"])
    optimiser.load_state_dict(state["optimiser"])
    schedule.load_state_dict(state["schedule"])
    torch.set_rng_state(state["torch_rng"])
