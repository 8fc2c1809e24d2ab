"""The graph masked autoencoder (GMAE) of COHO Sec. 3.2, in one file.

Every node is a block: its quantised layout code q_i (the DIM-Q bins of its BVAE mu, one of L per latent
dimension) or a learned mask token, plus its shape features s_i. A GAT encoder of depth D = 3 runs over the
city graph, its attention biased by each edge's centroid distance d_ij (GCN and GraphSAGE layers, for the
ablation, do not read d_ij), and gives the context features F;
an MLP decoder turns F into logits over the L bins of every latent dimension.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Dict, Optional, Tuple

import numpy as np
import torch
from torch import nn

from .graph_layers import GATLayer, TableNeighbours, make_layer


@dataclass(frozen=True)
class GMAEConfig:
    dims: int = 256          # latent dimensions of the BVAE (the length of q_i)
    levels: int = 20         # DIM-Q bins per dimension (L)
    hidden: int = 128
    heads: int = 4
    depth: int = 3           # D in the paper
    layer: str = "gat"       # gat (attention biased by edge distance) | gcn | sage (the ablation)
    features: int = 4        # s_i
    dropout: float = 0.1     # on the node features after each layer, in training only

    def as_dict(self) -> Dict:
        return asdict(self)


def shape_inputs(features: np.ndarray) -> np.ndarray:
    """s_i scaled for the network: log aspect, log area / 10^4 m2, convexity, centroid distance."""
    f = np.asarray(features, dtype=np.float64)
    return np.column_stack([np.log(np.maximum(f[:, 0], 1.0)), np.log(np.maximum(f[:, 1], 1.0) / 1e4),
                            f[:, 2], f[:, 3]]).astype(np.float32)


@dataclass
class FixedInputs:
    """The parts of the GMAE's input that do not change while a graph is generated."""

    shape: torch.Tensor           # (N, hidden): s_i embedded
    distance_bias: torch.Tensor   # (E, heads): the attention bias of each table entry's centroid distance


class GMAE(nn.Module):
    def __init__(self, config: GMAEConfig, centres: torch.Tensor) -> None:
        """``centres`` (dims, levels): the DIM-Q bin representatives, used to embed q as a latent vector."""
        super().__init__()
        self.config = config
        self.register_buffer("centres", centres.float(), persistent=True)
        self.embed_q = nn.Linear(config.dims, config.hidden)
        self.mask_token = nn.Parameter(torch.zeros(config.hidden))
        self.embed_s = nn.Sequential(nn.Linear(config.features, config.hidden), nn.ReLU(),
                                     nn.Linear(config.hidden, config.hidden))
        self.distance_bias = nn.Sequential(nn.Linear(1, 16), nn.ReLU(), nn.Linear(16, config.heads))
        self.layers = nn.ModuleList(make_layer(config.layer, config.hidden, config.hidden, config.heads)
                                    for _ in range(config.depth))
        self.norms = nn.ModuleList(nn.LayerNorm(config.hidden) for _ in range(config.depth))
        self.decoder = nn.Sequential(nn.Linear(config.hidden, 2 * config.hidden), nn.ReLU(),
                                     nn.Linear(2 * config.hidden, config.dims * config.levels))

    def embed(self, q: torch.Tensor, masked: torch.Tensor, s: torch.Tensor,
              shape: Optional[torch.Tensor] = None) -> torch.Tensor:
        """(N, hidden) node inputs: the embedded code (or the mask token where ``masked``) plus s_i embedded
        (``shape``, if given: ``embed_s(s)`` computed before)."""
        value = self.centres[torch.arange(self.config.dims)[None, :], q.clamp(min=0)]        # (N, dims)
        code = torch.where(masked[:, None], self.mask_token[None, :], self.embed_q(value))
        return code + (self.embed_s(s) if shape is None else shape)

    def fixed_inputs(self, s: torch.Tensor, graph: TableNeighbours, distance: torch.Tensor) -> FixedInputs:
        """What ``encode`` computes from the graph and the shapes alone: the same for every mask and code."""
        # on the real entries only (the table is padded to the largest degree)
        return FixedInputs(self.embed_s(s), self.distance_bias(graph.entries(distance).unsqueeze(-1)))

    def encode(self, q, masked, s, graph: TableNeighbours, distance: torch.Tensor,
               fixed: Optional[FixedInputs] = None) -> torch.Tensor:
        """The context features F (N, hidden); ``distance`` (N, K) in km per neighbour entry; ``fixed``:
        ``fixed_inputs`` of the same s, graph and distances, computed before (scheduled generation encodes
        one graph many times)."""
        fixed = self.fixed_inputs(s, graph, distance) if fixed is None else fixed
        bias = fixed.distance_bias
        h = self.embed(q, masked, s, fixed.shape).unsqueeze(0)
        for layer, norm in zip(self.layers, self.norms):
            out = layer(h, graph, bias) if isinstance(layer, GATLayer) else layer(h, graph)
            h = h + nn.functional.dropout(torch.relu(norm(out)), self.config.dropout, self.training)
        return h[0]

    def logits(self, features: torch.Tensor) -> torch.Tensor:
        """(N, dims, levels) logits of the DIM-Q bins from context features."""
        return self.decoder(features).view(-1, self.config.dims, self.config.levels)

    def logits_by_level(self, features: torch.Tensor) -> torch.Tensor:
        """(N, levels, dims): the logits of ``logits`` laid out level by level, so that what runs over the
        L bins of a dimension (a maximum, a cumulative sum) runs over whole rows of ``dims`` values: on a
        CPU many times faster than over a last axis of 20. The decoder's last layer is reordered for it."""
        dims, levels = self.config.dims, self.config.levels
        last = self.decoder[-1]
        weight = last.weight.view(dims, levels, -1).transpose(0, 1).reshape(dims * levels, -1)
        bias = last.bias.view(dims, levels).t().reshape(-1)
        return nn.functional.linear(self.decoder[:-1](features), weight, bias).view(-1, levels, dims)

    def forward(self, q, masked, s, graph, distance) -> Tuple[torch.Tensor, torch.Tensor]:
        features = self.encode(q, masked, s, graph, distance)
        return self.logits(features), features


def mask_ratio(rng: np.random.Generator, mean: float = 0.55, std: float = 0.25, low: float = 0.5,
               high: float = 1.0) -> float:
    """A mask ratio from N(mean, std) truncated to [low, high] (MAGE's prior, as COHO uses it)."""
    while True:
        r = rng.normal(mean, std)
        if low <= r <= high:
            return float(r)
