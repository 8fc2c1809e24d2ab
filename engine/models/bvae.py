"""The block variational autoencoder (BVAE) of COHO Sec. 3.1 / supplement Sec. 2, in one file.

A block is its slot grid (``codec``) and a condition: its shape as an occupancy mask in its own axis frame
(which (pos_x, pos_y) points lie inside the block) plus a few frame numbers. The encoder runs graph layers
over the slot grid and pools to mu and log sigma of the latent; the decoder maps the latent and the
condition back to every slot (exists, position, size, rotation, fill, shape, height) through graph layers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Dict, Tuple

import torch
from torch import nn

from .graph_layers import GridNeighbours, make_layer

SHAPE_CLASSES = 6
#: continuous slot targets, in this order, in the model's ``continuous`` output
CONTINUOUS = ("pos_x", "pos_y", "size_x", "size_y", "rotation", "fill")
MASK_SIDE = 16
COND_FRAME = 13   # log L, log W, W / L, fill of the rectangle, 9 axis offsets


@dataclass(frozen=True)
class BVAEConfig:
    rows: int = 6
    cols: int = 40
    layer: str = "gat"          # gat | gcn | sage
    hidden: int = 64
    heads: int = 4
    depth: int = 3
    latent: int = 256
    cond: int = 64
    # how the latent meets the slots: "slotwise" reads every slot's own features into the latent and writes
    # every slot its own share of it (a small code per slot through one linear map); "pooled" pools the slots
    # (mean and max) and gives every slot the same vector plus its embedding
    readout: str = "slotwise"
    slot_code: int = 16
    # width of the MLP from the slot codes to mu and log sigma (slot-wise readout; 0: 4 x hidden)
    readout_width: int = 0
    # dropout on the slot codes on both sides of the latent (slot-wise readout; training only)
    dropout: float = 0.0
    # loss weights (per slot means): existence, continuous attributes, shape class, height, KL
    w_exists: float = 32.0      # 16 until 0.9.1; 32 lowered the count error by a third (docs/bvae.md)
    w_continuous: float = 8.0
    w_shape: float = 0.2
    w_height: float = 1.0
    w_kl: float = 1e-3
    exists_pos_weight: float = 2.0
    # packed columns only: predict each grid row's building count (0 .. cols) and fill columns below it,
    # instead of deciding every slot's existence on its own
    row_counts: bool = False
    w_counts: float = 1.0
    # a block-level head that predicts the block's log built share (``bvae_data.built_share``); decoding
    # scales each block's sizes to it
    share_head: bool = False
    w_share: float = 1.0
    # a block-level head that predicts log(1 + the block's building count); decoding keeps that many slots,
    # those of the highest existence probability
    block_count: bool = False
    w_block_count: float = 1.0

    @property
    def slots(self) -> int:
        return self.rows * self.cols

    def as_dict(self) -> Dict:
        return asdict(self)


class Condition(nn.Module):
    """The block's shape: its 16 x 16 axis-frame occupancy mask through a small CNN, plus frame numbers."""

    def __init__(self, out: int) -> None:
        super().__init__()
        self.cnn = nn.Sequential(
            nn.Conv2d(1, 8, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(8, 16, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2), nn.Flatten())
        self.mlp = nn.Sequential(nn.Linear(16 * 16 + COND_FRAME, out), nn.ReLU(), nn.Linear(out, out))

    def forward(self, mask: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([self.cnn(mask.unsqueeze(1)), frame], dim=1))


class GraphStack(nn.Module):
    def __init__(self, config: BVAEConfig, in_dim: int) -> None:
        super().__init__()
        dims = [in_dim] + [config.hidden] * config.depth
        self.layers = nn.ModuleList(make_layer(config.layer, a, b, config.heads) for a, b in zip(dims, dims[1:]))
        self.norms = nn.ModuleList(nn.LayerNorm(config.hidden) for _ in range(config.depth))

    def forward(self, x, graph) -> torch.Tensor:
        for layer, norm in zip(self.layers, self.norms):
            h = torch.relu(norm(layer(x, graph)))
            x = h + x if h.shape == x.shape else h
        return x


class BVAE(nn.Module):
    """Encoder slots -> (mu, log sigma); decoder (z, condition) -> slot predictions."""

    def __init__(self, config: BVAEConfig, slot_features: int) -> None:
        super().__init__()
        self.config = config
        self.graph = GridNeighbours(config.rows, config.cols)
        self.slot_embedding = nn.Parameter(torch.randn(config.slots, config.hidden) * 0.02)
        self.condition = Condition(config.cond)
        self.encode_in = nn.Linear(slot_features, config.hidden)
        self.encoder = GraphStack(config, config.hidden)
        if config.readout == "slotwise":
            self.slot_out = nn.Linear(config.hidden, config.slot_code)
            pooled, width = config.slots * config.slot_code, config.readout_width or 4 * config.hidden
            self.slot_in = nn.Sequential(nn.Linear(config.latent + config.cond, config.slots * config.slot_code),
                                         nn.Unflatten(1, (config.slots, config.slot_code)),
                                         nn.Linear(config.slot_code, config.hidden))
        elif config.readout == "pooled":
            pooled, width = 2 * config.hidden, config.hidden
            self.slot_in = nn.Sequential(nn.Linear(config.latent + config.cond, config.hidden),
                                         nn.Unflatten(1, (1, config.hidden)))
        else:
            raise ValueError(f"unknown readout {config.readout!r}: slotwise or pooled")
        self.to_latent = nn.Sequential(nn.Linear(pooled + config.cond, width), nn.ReLU(),
                                       nn.Linear(width, 2 * config.latent))
        self.decoder = GraphStack(config, config.hidden)
        self.exists_head = nn.Linear(config.hidden, 1)
        self.continuous_head = nn.Sequential(nn.Linear(config.hidden, config.hidden), nn.ReLU(),
                                             nn.Linear(config.hidden, len(CONTINUOUS)))
        self.shape_head = nn.Linear(config.hidden, SHAPE_CLASSES)
        self.height_head = nn.Sequential(nn.Linear(config.hidden, config.hidden // 2), nn.ReLU(),
                                         nn.Linear(config.hidden // 2, 1))
        if config.share_head:
            self.share_head = nn.Sequential(nn.Linear(config.latent + config.cond, config.hidden), nn.ReLU(),
                                            nn.Linear(config.hidden, 1))
        if config.block_count:
            self.block_count_head = nn.Sequential(nn.Linear(config.latent + config.cond, config.hidden), nn.ReLU(),
                                                  nn.Linear(config.hidden, 1))
        if config.row_counts:
            self.count_head = nn.Sequential(nn.Linear(2 * config.hidden + config.latent, config.hidden), nn.ReLU(),
                                            nn.Linear(config.hidden, config.cols + 1))

    def encode(self, slots: torch.Tensor, cond: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        h = self.encode_in(slots) + self.slot_embedding
        h = self.encoder(h, self.graph)
        if self.config.readout == "slotwise":
            codes = nn.functional.dropout(self.slot_out(h), self.config.dropout, self.training)
            pooled = torch.cat([codes.flatten(1), cond], dim=1)
        else:
            pooled = torch.cat([h.mean(1), h.max(1).values, cond], dim=1)
        mu, log_sigma = self.to_latent(pooled).chunk(2, dim=1)
        return mu, log_sigma.clamp(-10.0, 4.0)

    def decode(self, z: torch.Tensor, cond: torch.Tensor) -> Dict[str, torch.Tensor]:
        zc = torch.cat([z, cond], dim=1)
        if self.config.readout == "slotwise":          # the slot codes, dropped out in training
            to_codes, to_hidden = self.slot_in[:2], self.slot_in[2]
            h = to_hidden(nn.functional.dropout(to_codes(zc), self.config.dropout, self.training))
        else:
            h = self.slot_in(zc)
        h = h + self.slot_embedding
        h = self.decoder(h, self.graph)
        out = {"exists": self.exists_head(h).squeeze(-1), "continuous": self.continuous_head(h),
               "shape": self.shape_head(h), "height": self.height_head(h).squeeze(-1)}
        if self.config.share_head:
            out["log_share"] = self.share_head(zc).squeeze(-1)
        if self.config.block_count:
            out["log_count"] = self.block_count_head(zc).squeeze(-1)
        if self.config.row_counts:
            rows = h.view(h.shape[0], self.config.rows, self.config.cols, -1)
            pooled = torch.cat([rows.mean(2), rows.max(2).values,
                                z.unsqueeze(1).expand(-1, self.config.rows, -1)], dim=-1)
            out["row_counts"] = self.count_head(pooled)                          # (B, rows, cols + 1)
        return out

    def existence(self, out: Dict[str, torch.Tensor]) -> torch.Tensor:
        """Existence logits per slot; from the row counts or the block's count where the model predicts them."""
        if self.config.block_count:
            count = (out["log_count"].exp() - 1.0).round().clamp(0, self.config.slots).long()     # (B,)
            rank = out["exists"].argsort(1, descending=True).argsort(1)
            return torch.where(rank < count[:, None], 10.0, -10.0)
        if not self.config.row_counts:
            return out["exists"]
        count = out["row_counts"].argmax(-1)                                      # (B, rows)
        columns = torch.arange(self.config.cols)
        live = columns[None, None, :] < count[..., None]
        return torch.where(live, 10.0, -10.0).reshape(count.shape[0], -1)

    def forward(self, slots, mask, frame, sample: bool = True):
        cond = self.condition(mask, frame)
        mu, log_sigma = self.encode(slots, cond)
        z = mu + torch.randn_like(mu) * log_sigma.exp() if sample else mu
        return self.decode(z, cond), mu, log_sigma, cond


def reconstruction_loss(config: BVAEConfig, out: Dict[str, torch.Tensor], target: Dict[str, torch.Tensor]) -> torch.Tensor:
    """The training loss without its KL term (``losses`` with mu = 0 and log sigma = 0, whose KL is 0)."""
    zeros = torch.zeros(out["exists"].shape[0], config.latent)
    return losses(config, out, target, zeros, zeros)["total"]


def losses(config: BVAEConfig, out: Dict[str, torch.Tensor], target: Dict[str, torch.Tensor],
           mu: torch.Tensor, log_sigma: torch.Tensor) -> Dict[str, torch.Tensor]:
    """Per-slot mean losses; attribute losses only on slots that hold a building (not on empty slots)."""
    exists = target["exists"]
    live = exists > 0.5
    n_live = live.sum().clamp(min=1)
    # empty slots outnumber buildings about 4 to 1: weigh the positives up to balance them
    positive = torch.tensor(config.exists_pos_weight, dtype=exists.dtype)
    parts = {"exists": nn.functional.binary_cross_entropy_with_logits(out["exists"], exists, pos_weight=positive)}
    sq = (out["continuous"] - target["continuous"]) ** 2
    parts["continuous"] = (sq.sum(-1) * live).sum() / n_live
    shape_ce = nn.functional.cross_entropy(out["shape"].reshape(-1, SHAPE_CLASSES), target["shape"].reshape(-1),
                                           reduction="none").view_as(exists)
    parts["shape"] = (shape_ce * live).sum() / n_live
    known = live & target["height_known"]
    parts["height"] = (((out["height"] - target["height"]) ** 2) * known).sum() / known.sum().clamp(min=1)
    parts["kl"] = (0.5 * (mu ** 2 + (2 * log_sigma).exp() - 1.0) - log_sigma).sum(1).mean()
    if "row_counts" in out:
        counts = exists.view(exists.shape[0], config.rows, config.cols).sum(-1).long()
        parts["counts"] = nn.functional.cross_entropy(out["row_counts"].reshape(-1, config.cols + 1), counts.reshape(-1))
    else:
        parts["counts"] = torch.zeros(())
    if "log_share" in out:
        built = target["built"]
        parts["share"] = (((out["log_share"] - target["log_share"]) ** 2) * built).sum() / built.sum().clamp(min=1)
    else:
        parts["share"] = torch.zeros(())
    if "log_count" in out:
        parts["block_count"] = ((out["log_count"] - torch.log1p(exists.sum(1))) ** 2).mean()
    else:
        parts["block_count"] = torch.zeros(())
    parts["total"] = (config.w_exists * parts["exists"] + config.w_continuous * parts["continuous"]
                      + config.w_shape * parts["shape"] + config.w_height * parts["height"]
                      + config.w_kl * parts["kl"] + config.w_counts * parts["counts"] + config.w_share * parts["share"]
                      + config.w_block_count * parts["block_count"])
    return parts
