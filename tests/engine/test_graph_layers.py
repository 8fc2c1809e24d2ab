"""Graph layers: GAT against a hand-computed case, the grid gather against the index table, GCN / SAGE."""

import numpy as np
import pytest
import torch

from engine.models.graph_layers import (GATLayer, GCNLayer, GridNeighbours, SAGELayer, TableNeighbours,
                                        grid_neighbours, neighbour_table)


def test_gat_matches_hand_computation_on_a_path():
    # path 0 - 1 - 2 with self loops, one head, 1-d features, W = 2, a_src = 1, a_dst = 0.5
    table, mask = neighbour_table(3, [(0, 1), (1, 2)])
    layer = GATLayer(1, 1, heads=1)
    with torch.no_grad():
        layer.linear.weight.fill_(2.0)
        layer.att_src.fill_(1.0)
        layer.att_dst.fill_(0.5)
    x = torch.tensor([[[1.0], [2.0], [3.0]]])
    out = layer(x, TableNeighbours(table, mask))[0, :, 0].tolist()
    h = np.array([2.0, 4.0, 6.0])

    def node(i, neighbours):
        e = np.array([h[i] * 1.0 + h[j] * 0.5 for j in neighbours])
        e = np.where(e > 0, e, 0.2 * e)
        a = np.exp(e - e.max()) / np.exp(e - e.max()).sum()
        return float((a * h[neighbours]).sum())

    expected = [node(0, [0, 1]), node(1, [1, 0, 2]), node(2, [2, 1])]
    assert out == pytest.approx(expected, rel=1e-5)


def test_grid_shift_gather_equals_index_table():
    rows, cols = 3, 4
    grid = GridNeighbours(rows, cols)
    table, mask = grid_neighbours(rows, cols)
    x = torch.randn(2, rows * cols, 3)
    shifted = grid.gather(x)
    indexed = x[:, table]
    # compare as sets per node: the same real neighbours, zeros elsewhere
    for n in range(rows * cols):
        a = sorted(map(tuple, shifted[0, n][grid.mask[n]].tolist()))
        b = sorted(map(tuple, indexed[0, n][mask[n]].tolist()))
        assert a == b
    assert torch.all(shifted[:, ~grid.mask] == 0)


@pytest.mark.parametrize("layer", [GATLayer(3, 8, heads=2), GCNLayer(3, 8), SAGELayer(3, 8)])
def test_layers_are_permutation_equivariant_on_a_table_graph(layer):
    table, mask = neighbour_table(4, [(0, 1), (1, 2), (2, 3)])
    x = torch.randn(1, 4, 3)
    out = layer(x, TableNeighbours(table, mask))
    perm = [3, 2, 1, 0]                                  # the path reversed is the same graph
    flipped = layer(x[:, perm], TableNeighbours(table, mask))
    assert torch.allclose(out[:, perm], flipped, atol=1e-5)


def test_aggregate_equals_the_weighted_sum_of_the_gather():
    from engine.models.graph_layers import GridNeighbours, TableNeighbours, neighbour_table
    torch.manual_seed(0)
    grid = GridNeighbours(3, 5)
    table, mask = neighbour_table(12, [(0, 1), (1, 2), (2, 7), (0, 11), (5, 6)])
    for graph, n in ((grid, 15), (TableNeighbours(table, mask), 12)):
        k = graph.mask.shape[1]
        weights, values = torch.rand(2, n, k, 3), torch.rand(2, n, 3, 4)
        expected = torch.einsum("bnkh,bnkhd->bnhd", weights * graph.mask[None, :, :, None], graph.gather(values))
        masked = weights * graph.mask[None, :, :, None]              # what attention gives off the graph: 0
        # the graph's own layout of entries
        own = graph.entries(masked, batched=True) if isinstance(graph, TableNeighbours) else masked
        assert torch.allclose(graph.aggregate(own, values), expected, atol=1e-6)


def test_attention_on_the_edge_list_equals_the_padded_softmax():
    """A table graph's attention over its real entries only (an edge list) gives the padded softmax's
    weights, on a graph whose largest degree is far above its mean, with and without an edge bias; its
    gradients are the padded ones too."""
    from engine.models.graph_layers import padded_attention
    torch.manual_seed(1)
    edges = [(0, k) for k in range(1, 9)] + [(9, 10), (10, 11), (3, 4)]          # a hub of degree 8
    graph = TableNeighbours(*neighbour_table(12, edges))
    for bias in (None, torch.randn(12, graph.mask.shape[1], 2)):
        score_i = torch.randn(3, 12, 2, requires_grad=True)
        score_j = torch.randn(3, 12, 2, requires_grad=True)
        padded = padded_attention(graph, score_i, score_j, bias, 0.2)
        listed = graph.attention(score_i, score_j, None if bias is None else graph.entries(bias), 0.2)
        assert torch.allclose(listed, graph.entries(padded, batched=True), atol=1e-6)
        assert torch.allclose(padded.sum(2), torch.ones(3, 12, 2), atol=1e-6)
        values = torch.randn(3, 12, 2)
        messages = graph.entries(padded, batched=True) * values[:, graph.edge_source]
        grad_padded = torch.autograd.grad(messages.sum(), (score_i, score_j))
        grad_listed = torch.autograd.grad((listed * values[:, graph.edge_source]).sum(), (score_i, score_j))
        assert all(torch.allclose(a, b, atol=1e-5) for a, b in zip(grad_padded, grad_listed))
