"""Graph layers in plain torch over a fixed graph given as a padded neighbour table.

A graph of N nodes is a neighbourhood object: ``gather(x)`` maps node values (B, N, ...) to each node's K
neighbours (B, N, K, ...), and ``mask`` (N, K) marks the real entries (self loops included); ``attention``
gives a softmax over each node's neighbours and ``aggregate`` sums values with such weights, both in the
graph's own layout of entries. Every block's slot grid has the same graph, so a batch is just node features
(B, N, F); ``GridNeighbours`` gathers by shifting the grid (its entries: (N, 5)), ``TableNeighbours`` by a
padded index table for any graph (its entries: the table's real ones, an edge list of E).

* ``GATLayer``: multi-head graph attention (Velickovic et al. 2018): e_ij = LeakyReLU(a_s . W h_i +
  a_d . W h_j), softmax over j in N(i) (self included), h_i' = concat_heads sum_j alpha_ij W h_j.
* ``GCNLayer``: Kipf and Welling: h_i' = sum_j W h_j / sqrt(d_i d_j) over N(i) with self loops.
* ``SAGELayer``: GraphSAGE with mean aggregation: h_i' = W_s h_i + W_n mean_{j in N(i)} h_j.
"""

from __future__ import annotations

import warnings
from typing import Optional, Sequence, Tuple

import numpy as np
import torch
from torch import nn

# torch 1.13 warns that scatter_reduce (the largest attention logit of each node, below) is in beta
warnings.filterwarnings("ignore", message=r"scatter_reduce\(\) is in beta", category=UserWarning)


class GridNeighbours(nn.Module):
    """The 4-neighbour rows x cols grid with self loops, gathered by shifting instead of indexing.

    ``gather(x)`` returns (B, N, 5, ...) in the order self, up, down, left, right (zeros off the grid), the
    same layout as ``grid_neighbours``; ``mask`` marks the entries on the grid. Shifts are much cheaper to
    differentiate on a CPU than an index gather.
    """

    def __init__(self, rows: int, cols: int) -> None:
        super().__init__()
        self.rows, self.cols = rows, cols
        _, mask = grid_neighbours(rows, cols)
        grid = np.zeros((rows * cols, 5), dtype=bool)
        for r in range(rows):
            for c in range(cols):
                grid[r * cols + c] = [True, r > 0, r < rows - 1, c > 0, c < cols - 1]
        self.register_buffer("mask", torch.from_numpy(grid), persistent=False)

    def gather(self, x: torch.Tensor) -> torch.Tensor:
        b, n = x.shape[:2]
        rest = x.shape[2:]
        g = x.reshape(b, self.rows, self.cols, -1)
        p = nn.functional.pad(g, (0, 0, 1, 1, 1, 1))
        r, c = self.rows, self.cols
        stacked = torch.stack([g, p[:, 0:r, 1:c + 1], p[:, 2:r + 2, 1:c + 1], p[:, 1:r + 1, 0:c],
                               p[:, 1:r + 1, 2:c + 2]], dim=3)
        return stacked.reshape(b, n, 5, *rest)

    def attention(self, score_i: torch.Tensor, score_j: torch.Tensor, edge_bias: Optional[torch.Tensor],
                  negative_slope: float) -> torch.Tensor:
        """GAT's weights (B, N, 5, H): softmax over each node's entries of LeakyReLU(score_i + score_j + bias)
        for (B, N, H) scores of the receiving and the sending node; 0 off the grid."""
        return padded_attention(self, score_i, score_j, edge_bias, negative_slope)

    def aggregate(self, weights: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """sum_k weights[:, :, k] * gather(x)[:, :, k] without materialising the gather: (B, N, K, H) weights
        and (B, N, H, D) values give (B, N, H, D), one shifted multiply-add per neighbour direction."""
        b, n = x.shape[:2]
        r, c = self.rows, self.cols
        g = x.reshape(b, r, c, *x.shape[2:])
        w = weights.reshape(b, r, c, 5, weights.shape[-1], 1)
        out = w[:, :, :, 0] * g
        out[:, 1:] += w[:, 1:, :, 1] * g[:, :-1]          # up: the row above
        out[:, :-1] += w[:, :-1, :, 2] * g[:, 1:]         # down
        out[:, :, 1:] += w[:, :, 1:, 3] * g[:, :, :-1]    # left
        out[:, :, :-1] += w[:, :, :-1, 4] * g[:, :, 1:]   # right
        return out.reshape(b, n, *x.shape[2:])


class TableNeighbours(nn.Module):
    """Any graph as a padded neighbour table (N, K) with its mask; ``gather`` indexes.

    K is the largest degree, many times the mean in a city graph (117 against 5.7 entries a block where 50 k
    blocks of six cities are tiled), so ``attention`` and ``aggregate`` work on the real entries only, an edge list of E
    (``edge_target``, ``edge_slot``: the mask's entries in row order; ``edge_source``: their neighbours).
    """

    def __init__(self, table: torch.Tensor, mask: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("table", table, persistent=False)
        self.register_buffer("mask", mask, persistent=False)
        target, slot = mask.nonzero(as_tuple=True)
        self.register_buffer("edge_target", target, persistent=False)
        self.register_buffer("edge_slot", slot, persistent=False)
        self.register_buffer("edge_source", table[target, slot], persistent=False)

    def gather(self, x: torch.Tensor) -> torch.Tensor:
        return x[:, self.table]

    def entries(self, padded: torch.Tensor, batched: bool = False) -> torch.Tensor:
        """The real entries of a padded tensor: (N, K, ...) to (E, ...), or ``batched`` (B, N, K, ...) to
        (B, E, ...)."""
        if batched:
            return padded[:, self.edge_target, self.edge_slot]
        return padded[self.edge_target, self.edge_slot]

    def attention(self, score_i: torch.Tensor, score_j: torch.Tensor, edge_bias: Optional[torch.Tensor],
                  negative_slope: float) -> torch.Tensor:
        """GAT's weights per real entry (B, E, H): softmax over each node's entries of LeakyReLU(score_i +
        score_j + bias) for (B, N, H) scores; ``edge_bias`` (E, H) or (B, E, H). The largest logit of each
        node is taken out before the exponential (a constant: the softmax is the same without it)."""
        e = score_i[:, self.edge_target] + score_j[:, self.edge_source]                       # (B, E, H)
        if edge_bias is not None:
            e = e + edge_bias
        e = nn.functional.leaky_relu(e, negative_slope)
        index = self.edge_target[None, :, None].expand_as(e)
        top = torch.full_like(score_i, float("-inf")).scatter_reduce_(1, index, e.detach(), "amax")
        weights = (e - top[:, self.edge_target]).exp()
        total = torch.zeros_like(score_i).index_add_(1, self.edge_target, weights)
        return weights / total[:, self.edge_target]

    def aggregate(self, weights: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """sum over each node's real entries of weights * the neighbour's x: (B, E, H) weights and (B, N, H,
        D) values to (B, N, H, D)."""
        values = weights.unsqueeze(-1) * x[:, self.edge_source]
        return x.new_zeros(x.shape).index_add_(1, self.edge_target, values)


def padded_attention(graph, score_i: torch.Tensor, score_j: torch.Tensor, edge_bias: Optional[torch.Tensor],
                     negative_slope: float) -> torch.Tensor:
    """GAT's weights over a padded neighbourhood (B, N, K, H), 0 where ``graph.mask`` has no entry."""
    e = score_i.unsqueeze(2) + graph.gather(score_j)                                       # (B, N, K, H)
    if edge_bias is not None:
        e = e + edge_bias
    e = nn.functional.leaky_relu(e, negative_slope)
    e = e.masked_fill(~graph.mask[None, :, :, None], float("-inf"))
    return torch.softmax(e, dim=2)


def grid_neighbours(rows: int, cols: int, self_loops: bool = True) -> Tuple[torch.Tensor, torch.Tensor]:
    """Padded neighbour table (N, 5) and mask of the rows x cols 4-neighbour grid, both directions."""
    n = rows * cols
    table = np.zeros((n, 5), dtype=np.int64)
    mask = np.zeros((n, 5), dtype=bool)
    for r in range(rows):
        for c in range(cols):
            i = r * cols + c
            entries = [(r, c)] if self_loops else []
            entries += [(r + dr, c + dc) for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))
                        if 0 <= r + dr < rows and 0 <= c + dc < cols]
            for k, (rr, cc) in enumerate(entries):
                table[i, k], mask[i, k] = rr * cols + cc, True
    return torch.from_numpy(table), torch.from_numpy(mask)


def neighbour_table(n: int, edges: Sequence[Tuple[int, int]], self_loops: bool = True):
    """Padded neighbour table of an arbitrary undirected graph (edges listed once): node i's row is i itself
    (with ``self_loops``), then its neighbours in the order their edges are listed. Vectorised."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    owner = np.concatenate([e[:, 0], e[:, 1]])
    value = np.concatenate([e[:, 1], e[:, 0]])
    order_key = np.concatenate([2 * np.arange(len(e)), 2 * np.arange(len(e)) + 1])   # the order of appends
    if self_loops:
        owner = np.concatenate([np.arange(n), owner])
        value = np.concatenate([np.arange(n), value])
        order_key = np.concatenate([np.full(n, -1), order_key])
    order = np.lexsort((order_key, owner))
    owner, value = owner[order], value[order]
    counts = np.bincount(owner, minlength=n)
    position = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
    k = max(1, int(counts.max()) if n else 1)
    table = np.zeros((n, k), dtype=np.int64)
    mask = np.zeros((n, k), dtype=bool)
    table[owner, position] = value
    mask[owner, position] = True
    return torch.from_numpy(table), torch.from_numpy(mask)


class GATLayer(nn.Module):
    def __init__(self, in_dim: int, out_dim: int, heads: int = 4, negative_slope: float = 0.2) -> None:
        super().__init__()
        if out_dim % heads:
            raise ValueError(f"out_dim {out_dim} must be a multiple of heads {heads}")
        self.heads, self.head_dim = heads, out_dim // heads
        self.linear = nn.Linear(in_dim, out_dim, bias=False)
        self.att_src = nn.Parameter(torch.empty(heads, self.head_dim))
        self.att_dst = nn.Parameter(torch.empty(heads, self.head_dim))
        self.bias = nn.Parameter(torch.zeros(out_dim))
        self.negative_slope = negative_slope
        nn.init.xavier_uniform_(self.att_src)
        nn.init.xavier_uniform_(self.att_dst)

    def forward(self, x: torch.Tensor, graph, edge_bias: Optional[torch.Tensor] = None) -> torch.Tensor:
        """``edge_bias`` (optional, in the graph's layout of entries: (N, 5, H) on the grid, (E, H) on a
        table; or batched) is added to the attention logits."""
        b, n, _ = x.shape
        h = self.linear(x).view(b, n, self.heads, self.head_dim)                 # (B, N, H, D)
        score_i = (h * self.att_src).sum(-1)                                     # (B, N, H) the receiving node
        score_j = (h * self.att_dst).sum(-1)                                     # (B, N, H) the sending node
        alpha = graph.attention(score_i, score_j, edge_bias, self.negative_slope)
        out = graph.aggregate(alpha, h)                                          # (B, N, H, D)
        return out.reshape(b, n, -1) + self.bias


class GCNLayer(nn.Module):
    def __init__(self, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.linear = nn.Linear(in_dim, out_dim)

    def forward(self, x: torch.Tensor, graph) -> torch.Tensor:
        mask = graph.mask
        degree = mask.sum(1).clamp(min=1).to(x.dtype)                            # self loops included
        neighbour_degree = graph.gather(degree[None, :, None])[0, :, :, 0]        # (N, K), 0 off the graph
        norm = (degree[:, None] * neighbour_degree.clamp(min=1)).rsqrt() * mask  # (N, K)
        h = self.linear(x)
        return (norm[None, :, :, None] * graph.gather(h)).sum(2)


class SAGELayer(nn.Module):
    def __init__(self, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.self_linear = nn.Linear(in_dim, out_dim)
        self.neighbour_linear = nn.Linear(in_dim, out_dim, bias=False)

    def forward(self, x: torch.Tensor, graph) -> torch.Tensor:
        mask = graph.mask
        weights = mask.to(x.dtype) / mask.sum(1, keepdim=True).clamp(min=1)    # mean over the table
        mean = (weights[None, :, :, None] * graph.gather(x)).sum(2)
        return self.self_linear(x) + self.neighbour_linear(mean)


def make_layer(kind: str, in_dim: int, out_dim: int, heads: int) -> nn.Module:
    if kind == "gat":
        return GATLayer(in_dim, out_dim, heads)
    if kind == "gcn":
        return GCNLayer(in_dim, out_dim)
    if kind == "sage":
        return SAGELayer(in_dim, out_dim)
    raise ValueError(f"unknown graph layer {kind!r}: gat, gcn or sage")
