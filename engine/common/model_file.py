"""Model files: a ``torch.save`` of tensors and text, written atomically, read with ``weights_only=True``.

torch 1.13's ``weights_only`` loader reads tensors, strings and ints but not Python floats, so every
non-tensor value (configs, metadata) travels as JSON text. Reading names the problem of a missing, corrupt
or foreign file instead of raising torch's own errors.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
from typing import Dict, List

import numpy as np
import torch

from .errors import InputError
from .files import atomic_path

CHECKPOINT_FORMAT = "coho-checkpoint/1"


def save_payload(path: str, payload: Dict) -> None:
    """``payload`` to ``path``, complete or not at all (``files.atomic_path``). Serialised in memory first:
    torch's own file writer aborts the process (a C++ ``terminate``) when the disk fills, where Python's
    raises an ``OSError`` that ends as one ``error:`` line."""
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    with atomic_path(path) as temporary:
        with open(temporary, "wb") as handle:
            handle.write(buffer.getbuffer())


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


def require(payload: Dict, kinds: Dict[str, type], path: str, what: str) -> None:
    """Refuse a payload that lacks one of ``kinds``' keys or holds another kind of value there (a tensor, a
    text, a dict of tensors); then every floating tensor anywhere in it must be finite."""
    missing = [key for key in kinds if key not in payload]
    if missing:
        raise InputError(f"{path}: a broken {what} model file: it has no {', '.join(map(repr, missing))}")
    for key, kind in kinds.items():
        value = payload[key]
        if not isinstance(value, kind) or (kind is dict and not all(
                isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in value.items())):
            found = type(value).__name__
            raise InputError(f"{path}: a broken {what} model file: its {key!r} is a {found}, not "
                             f"{'a dict of tensors' if kind is dict else 'a ' + kind.__name__}")
    check_finite(payload, path, what)


def check_finite(payload: Dict, path: str, what: str) -> None:
    """Refuse NaN or infinite values in any floating tensor of the payload (weights, normaliser, bins)."""
    def tensors(value, name):
        if isinstance(value, torch.Tensor):
            yield name, value
        elif isinstance(value, dict):
            for key, item in value.items():
                yield from tensors(item, f"{name}.{key}" if name else str(key))
        elif isinstance(value, (list, tuple)):
            for k, item in enumerate(value):
                yield from tensors(item, f"{name}[{k}]")
    for name, tensor in tensors(payload, ""):
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise InputError(f"{path}: the {what} model file holds NaN or infinite values ({name}): a broken "
                             f"or diverged model; train it again")


def json_text(payload: Dict, key: str, path: str, what: str, kind: type = dict):
    """The JSON text ``payload[key]`` decoded (a dict by default); anything else an InputError."""
    text = payload.get(key)
    if not isinstance(text, str):
        raise InputError(f"{path}: a broken {what} model file: its {key!r} is no JSON text")
    try:
        value = json.loads(text)
    except ValueError as err:
        raise InputError(f"{path}: a broken {what} model file: its {key!r} is not JSON ({err})") from err
    if not isinstance(value, kind):
        raise InputError(f"{path}: a broken {what} model file: its {key!r} is a JSON {type(value).__name__}, "
                         f"not a {kind.__name__}")
    return value


def config_from(cls, payload: Dict, key: str, path: str, what: str):
    """The dataclass ``cls`` from the JSON object ``payload[key]``: an unknown key, a value of another type
    than the field's default, or a number that is not finite is an InputError naming it."""
    values = json_text(payload, key, path, what)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise InputError(f"{path}: the {what} model's {key} has unknown key(s) {', '.join(map(repr, unknown))} "
                         f"(made by another version?)")
    for name, value in values.items():
        default = fields[name].default
        kinds = (int, float) if isinstance(default, float) else (type(default),)
        wrong = not isinstance(value, kinds) or (isinstance(value, bool) and not isinstance(default, bool))
        if wrong or (isinstance(value, float) and not math.isfinite(value)):
            raise InputError(f"{path}: the {what} model's {key} has {name} = {value!r}, not a finite "
                             f"{type(default).__name__}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as err:
        raise InputError(f"{path}: the {what} model's {key} is not valid ({err})") from err


def build_model(make, path: str, what: str):
    """``make()`` (a model's constructor call), its refusal of the file's config an InputError."""
    try:
        return make()
    except (TypeError, ValueError, RuntimeError, KeyError, IndexError, ZeroDivisionError) as err:
        raise InputError(f"{path}: the {what} model file's config makes no model ({type(err).__name__}: {err})") \
            from err


def load_state(model: torch.nn.Module, state: Dict, path: str) -> None:
    try:
        model.load_state_dict(state)
    except (RuntimeError, TypeError, KeyError) as err:
        raise InputError(f"{path}: the weights do not fit the model the file describes ({err})") from err
    model.train(False)


def content_sha256(items: Dict[str, object]) -> str:
    """The sha256 of named texts, numbers and arrays (tensors, numpy) in a canonical byte stream: names in
    sorted order, each array as its dtype, shape and little-endian bytes; the same content gives the same
    hash whatever file or process it came from."""
    digest = hashlib.sha256()
    for name in sorted(items):
        value = items[name]
        digest.update(name.encode() + b"\0")
        if isinstance(value, torch.Tensor):
            value = value.detach().cpu().contiguous().numpy()
        if isinstance(value, np.ndarray):
            array = np.ascontiguousarray(value)
            if array.dtype.byteorder == ">":
                array = array.astype(array.dtype.newbyteorder("<"))
            digest.update(f"{array.dtype.str}{array.shape}".encode() + b"\0" + array.tobytes())
        else:
            digest.update(json.dumps(value, sort_keys=True).encode())
        digest.update(b"\0")
    return digest.hexdigest()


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
    require(payload, {"structure": str, "tensors": list}, path, "training checkpoint")
    structure = json_text(payload, "structure", path, "training checkpoint")
    try:
        return _unpack(structure, payload["tensors"])
    except (KeyError, IndexError, TypeError) as err:
        raise InputError(f"{path}: a broken training checkpoint ({type(err).__name__}: {err})") from err


def training_state(model: torch.nn.Module, optimiser, schedule) -> Dict:
    """What a checkpoint needs of the training objects, torch's random state included."""
    return {"model": model.state_dict(), "optimiser": optimiser.state_dict(), "schedule": schedule.state_dict(),
            "torch_rng": torch.get_rng_state()}


def restore_training(state: Dict, model: torch.nn.Module, optimiser, schedule, path: str = "the checkpoint") -> None:
    """The inverse of ``training_state``; a checkpoint of another model is an InputError."""
    try:
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        schedule.load_state_dict(state["schedule"])
        torch.set_rng_state(state["torch_rng"])
    except (RuntimeError, KeyError, ValueError, TypeError) as err:
        raise InputError(f"{path}: the checkpoint does not fit this model ({str(err).splitlines()[0]}); "
                         "remove it or name another --checkpoint") from err


def run_identity(**parts) -> str:
    """What makes a training run the one a checkpoint continues (its data, configs, block VAE), as text."""
    return json.dumps(parts, sort_keys=True, default=str)


def check_run(state: Dict, run: str, path: str) -> None:
    """Refuse to resume from the checkpoint of another run (other cities, configs or block VAE); a checkpoint
    without the record (0.9.4 and earlier) is taken as it is."""
    recorded = state.get("run")
    if recorded is None or recorded == run:
        return
    before, now = json.loads(recorded), json.loads(run)
    differ = sorted(k for k in set(before) | set(now) if before.get(k) != now.get(k))
    raise InputError(f"{path}: the checkpoint is of another training run (its {', '.join(differ)} differ); "
                     "resume with the same options, or remove it or name another --checkpoint")
