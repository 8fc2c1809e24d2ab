"""The GMAE's side of a city and its model file: a city's codes (``city_codes``: the block VAE's DIM-Q bins
of every block it can encode), the tensors of a graph (``graph_tensors``), the code bank, the model file
saved and loaded (``load_gmae``) and its pairing with the block VAE whose codes it predicts
(``check_pair``). Training (``train_gmae``) and generation both use it; it imports nothing from training.

A city's codes: every block the BVAE learns from (occupied or known empty, not cut by the data extent) has
q_i, the DIM-Q bins of its BVAE mu; other blocks (unknown, at the edge) are context only, always masked and
never a target. The spatial split of the BVAE (whole 1 km cells) decides which blocks are training targets.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Dict, Optional, Sequence

import numpy as np
import torch

from ..common.errors import InputError
from ..common.model_file import (build_model, config_from, json_text, load_payload, load_state, require,
                                 save_payload)
from ..common.progress import ProgressCallback, substep
from ..graph.citygraph import CityGraph
from .bvae_data import BlockArrays, TRAIN, block_split, encode_graphs, trainable_blocks
from .bvae_model import LoadedBVAE, encode_all
from .gmae import GMAE, GMAEConfig, shape_inputs
from .graph_layers import neighbour_table

MODEL_FORMAT = "coho-gmae/1"


@dataclass
class CityCodes:
    name: str
    q: np.ndarray          # (n, D) int64, -1 where the block has no code
    has_code: np.ndarray   # (n,) bool
    split: Optional[np.ndarray]   # (n,) 0 / 1 / 2; None where not asked for (``city_codes``)
    s: np.ndarray          # (n, 4) network inputs of s_i
    centroids: np.ndarray  # (n, 2) metres
    edges: np.ndarray      # (m, 2)

    def in_split(self, split: int) -> np.ndarray:
        """Whether each block has a code and lies in the spatial split ``split`` (bool per block)."""
        if self.split is None:
            raise ValueError(f"{self.name}: codes made without their spatial split (city_codes(with_split=True))")
        return self.has_code & (self.split == split)


#: blocks a city's codes are made the codec's arrays of between two progress reports (``city_codes``)
ENCODE_PIECE = 16
#: the share of ``city_codes``' progress that the codec's arrays take (then the BVAE encoder's batches)
ENCODE_SHARE = 0.8


def city_codes(graph: CityGraph, bvae: LoadedBVAE, seed: int = 0,
               only: Optional[np.ndarray] = None, progress: Optional[ProgressCallback] = None,
               with_split: bool = True) -> CityCodes:
    """q_i of every block the BVAE can encode (``has_code``); the rest marked as having no code.

    ``only`` (bool per block) encodes just those blocks (e.g. the priors of a generation): the others that
    could have a code keep ``has_code`` but their q stays -1. ``progress``, if given, is called after every
    ``ENCODE_PIECE`` blocks made the codec's arrays and after each batch of the BVAE encoder; a callback
    that raises (``progress.Cancelled``) stops the work there. The codes are the same with and without it
    (each block's arrays are its own; the encoder's batches are the same). ``with_split`` False leaves out
    the spatial split (training's targets; 0.5 s on Queens), which generation never reads.
    """
    has_code = np.zeros(graph.n_blocks, dtype=bool)
    has_code[trainable_blocks(graph)] = True
    wanted = np.flatnonzero(has_code & (True if only is None else only))
    if progress is None:
        arrays = encode_graphs([graph], bvae.codec, seed=seed, blocks=[wanted])
    else:
        arrays = _encoded_in_pieces(graph, bvae, seed, wanted, progress)
    q = np.full((graph.n_blocks, bvae.dimq.centres.shape[0]), -1, dtype=np.int64)
    if len(arrays):
        mu, _ = encode_all(bvae.model, arrays, np.arange(len(arrays)), bvae.norm, bvae.codec,
                           progress=None if progress is None else substep(progress, ENCODE_SHARE, 1.0))
        q[arrays.block.astype(int)] = bvae.dimq.quantise(mu)
    split = block_split(graph, seed) if with_split else None
    return CityCodes(graph.name, q, has_code, split, shape_inputs(graph.features),
                     graph.centroids, graph.edges)


def _encoded_in_pieces(graph: CityGraph, bvae: LoadedBVAE, seed: int, wanted: np.ndarray,
                       progress: ProgressCallback) -> BlockArrays:
    """``encode_graphs`` of ``wanted``, ``ENCODE_PIECE`` blocks at a time with a progress report after each:
    the same arrays as in one call."""
    pieces = []
    for start in range(0, max(len(wanted), 1), ENCODE_PIECE):
        pieces.append(encode_graphs([graph], bvae.codec, seed=seed, blocks=[wanted[start:start + ENCODE_PIECE]]))
        progress(ENCODE_SHARE * min(start + ENCODE_PIECE, len(wanted)) / max(len(wanted), 1), "encoding blocks")
    return BlockArrays(*(np.concatenate([getattr(p, k) for p in pieces]) for k in BlockArrays.FIELDS),
                       [graph.name])


def graph_tensors(q, masked, s, edges, centroids, targets=None) -> Dict[str, torch.Tensor]:
    table, mask = neighbour_table(len(q), edges)
    distance = np.hypot(*(centroids[:, None, :] - centroids[table.numpy()]).transpose(2, 0, 1)) / 1000.0
    out = {"q": torch.from_numpy(np.asarray(q, dtype=np.int64)), "masked": torch.from_numpy(np.asarray(masked)),
           "s": torch.from_numpy(np.asarray(s, dtype=np.float32)), "table": table, "mask": mask,
           "distance": torch.from_numpy(np.where(mask.numpy(), distance, 0.0).astype(np.float32))}
    if targets is not None:
        out["targets"] = torch.from_numpy(np.asarray(targets))
    return out


@dataclass
class CodeBank:
    """The training blocks' shape inputs and codes: what the ``copy`` baseline copies from."""

    s: np.ndarray   # (n, 4) float32
    q: np.ndarray   # (n, D) codes

    @classmethod
    def of(cls, cities: Sequence[CityCodes], split: int = TRAIN) -> "CodeBank":
        rows = [(c.s[k], c.q[k]) for c in cities for k in np.flatnonzero(c.in_split(split))]
        dims = cities[0].q.shape[1] if cities else 0
        return cls(np.array([r[0] for r in rows], np.float32).reshape(-1, 4),
                   np.array([r[1] for r in rows], np.int64).reshape(-1, dims))


def save_gmae(path: str, model: GMAE, meta: Dict, bank: CodeBank, bvae_sha256: str) -> None:
    """The model file; ``bvae_sha256``: the identity (``LoadedBVAE.sha256``) of the block VAE whose codes it
    was trained on, which ``check_pair`` holds a block VAE to."""
    payload = {"format": MODEL_FORMAT, "config": json.dumps(model.config.as_dict()), "state": model.state_dict(),
               "meta": json.dumps(meta), "bank_s": torch.from_numpy(bank.s),
               "bank_q": torch.from_numpy(bank.q.astype(np.int16)), "bvae_sha256": bvae_sha256}
    save_payload(path, payload)


def load_gmae(path: str, bvae: Optional[LoadedBVAE] = None, bvae_path: str = "the block VAE") -> GMAE:
    """The GMAE of a model file, with ``meta`` (training record), ``bank`` (the training blocks' codes) and
    ``bvae_sha256`` (the block VAE it was trained on, None in files made by 0.9.4 and earlier); with ``bvae``, refused
    unless that is the block VAE (``check_pair``). A broken file (a missing part, a config that is not JSON
    or has an unknown key, weights that do not fit or are not finite) is an InputError."""
    what = "GMAE"
    payload = load_payload(path, MODEL_FORMAT, what)
    if "bank_s" not in payload or "bank_q" not in payload:
        if "config" in payload and "state" in payload:
            raise InputError(f"{path}: a GMAE file without its code bank (made by an older version): train it again")
    require(payload, {"config": str, "state": dict, "meta": str, "bank_s": torch.Tensor, "bank_q": torch.Tensor},
            path, what)
    config = config_from(GMAEConfig, payload, "config", path, what)
    centres = payload["state"].get("centres")
    if centres is None or centres.ndim != 2 or tuple(centres.shape) != (config.dims, config.levels):
        raise InputError(f"{path}: a broken {what} model file: its DIM-Q centres do not fit its config "
                         f"({config.dims} x {config.levels})")
    model = build_model(lambda: GMAE(config, centres), path, what)
    load_state(model, payload["state"], path)
    model.meta = json_text(payload, "meta", path, what)
    bank_s, bank_q = payload["bank_s"].numpy(), payload["bank_q"].numpy().astype(np.int64)
    if bank_s.ndim != 2 or bank_s.shape[1] != config.features or bank_q.shape != (len(bank_s), config.dims) or \
            (bank_q.size and (bank_q.min() < 0 or bank_q.max() >= config.levels)):
        raise InputError(f"{path}: a broken {what} model file: its code bank {tuple(bank_s.shape)}, "
                         f"{tuple(bank_q.shape)} does not fit its config ({config.dims} codes of {config.levels} bins)")
    model.bank = CodeBank(bank_s, bank_q)
    record = payload.get("bvae_sha256")
    if record is not None and not isinstance(record, str):
        raise InputError(f"{path}: a broken {what} model file: its bvae_sha256 is no text")
    model.bvae_sha256 = record
    if bvae is not None:
        check_pair(model, bvae, path, bvae_path)
    return model


def check_pair(gmae: GMAE, bvae: LoadedBVAE, gmae_path: str = "the GMAE", bvae_path: str = "the block VAE") -> None:
    """Refuse a GMAE and a block VAE that do not belong together: the GMAE predicts the DIM-Q codes of the
    block VAE it was trained on (its file records that one's ``sha256``), which another block VAE decodes
    into other layouts (or cannot: other dimensions or bins)."""
    record = getattr(gmae, "bvae_sha256", None)
    if record is None:
        raise InputError(f"{gmae_path}: the GMAE file does not record which block VAE made its codes (made by 0.9.4 or "
                         f"earlier): train it again with train-gmae on {bvae_path}")
    if record != bvae.sha256():
        raise InputError(f"{gmae_path} was trained on the codes of another block VAE than {bvae_path} (block VAE "
                         f"{record[:12]}..., given {bvae.sha256()[:12]}...): give the block VAE it was trained on "
                         f"(--bvae), or train a GMAE on this one")
