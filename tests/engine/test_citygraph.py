"""City graphs from real OSM windows: blocks, features, assignment, adjacency, file round trip."""

import json

import numpy as np
import pytest

from engine.graph.adjacency import community, induced_edges
from engine.graph.citygraph import prepare
from engine.graph.features import FEATURE_NAMES
from engine.graph.graph_file import read_city_graph, write_city_graph
from tests.conftest import digest


def test_queens_window_blocks_and_features(queens_window_graph):
    g = queens_window_graph
    summary = g.summary()
    assert 60 <= summary["blocks"] <= 160
    assert summary["occupied_blocks"] >= 0.7 * summary["blocks"]
    assert summary["assigned_pct"] > 95.0
    aspect, area, convexity, centre = g.features.T
    assert np.all(aspect >= 1.0) and np.all(area >= 500.0) and np.all(area <= 2e6)
    assert np.all((convexity > 0.0) & (convexity <= 1.0 + 1e-9))
    assert np.all((centre >= 0.0) & (centre <= 1.0)) and centre.max() == pytest.approx(1.0)
    # Queens Village: 7 m median height tag, nearly every building has one
    heights = g.heights[g.building_block >= 0]
    assert np.isfinite(heights).mean() > 0.99 and 5.0 < np.nanmedian(heights) < 9.0


def test_every_assigned_building_lies_in_its_block(queens_window_graph):
    g = queens_window_graph
    for i in np.flatnonzero(g.building_block >= 0)[::25]:
        assert g.blocks[g.building_block[i]].buffer(1.0).contains(g.buildings[i].centroid)


def test_adjacency_is_a_simple_undirected_graph(queens_window_graph):
    g = queens_window_graph
    e = g.edges
    assert len(e) > g.n_blocks            # a street grid: mean degree above 2
    assert np.all(e[:, 0] < e[:, 1])      # stored once, i < j, no self loops
    assert len({tuple(p) for p in e.tolist()}) == len(e)
    degree = np.bincount(e.ravel(), minlength=g.n_blocks)
    assert 3.0 < degree.mean() < 8.0
    # adjacent blocks are close: their boundaries within the bridging distance
    for i, j in e[::7]:
        assert g.blocks[i].distance(g.blocks[j]) <= 20.0 + 1e-6
    assert np.all(g.edge_distance > 0)


def test_community_is_the_500m_neighbourhood(queens_window_graph):
    g = queens_window_graph
    nodes = community(g.centroids, 0, 500.0)
    assert 0 in nodes and np.all(np.hypot(*(g.centroids[nodes] - g.centroids[0]).T) <= 500.0)
    sub = induced_edges(g.edges, nodes)
    assert np.all(sub < len(nodes)) and len(sub) <= len(g.edges)


def test_prepare_is_deterministic(helsinki_pbf):
    a, b = prepare([helsinki_pbf]), prepare([helsinki_pbf])
    assert np.array_equal(a.features, b.features) and np.array_equal(a.edges, b.edges)
    assert np.array_equal(a.building_block, b.building_block)


def test_city_graph_file_round_trip_and_input_untouched(tmp_path, helsinki_pbf, helsinki_graph):
    before = digest(helsinki_pbf)
    path = str(tmp_path / "helsinki.gpkg")
    write_city_graph(helsinki_graph, path)
    back = read_city_graph(path)
    assert digest(helsinki_pbf) == before
    assert back.n_blocks == helsinki_graph.n_blocks and back.crs == "EPSG:32635"
    assert np.allclose(back.features, helsinki_graph.features)
    assert np.array_equal(back.edges, helsinki_graph.edges)
    assert np.array_equal(back.known, helsinki_graph.known)
    assert np.array_equal(back.building_block, helsinki_graph.building_block)
    assert np.allclose(back.heights, helsinki_graph.heights, equal_nan=True)
    assert back.metadata["format_version"] == "2"
    assert json.loads(back.metadata["report"])["faces_block"] == helsinki_graph.n_blocks


def test_city_graph_file_layers_and_fields(tmp_path, helsinki_graph):
    from osgeo import ogr
    path = str(tmp_path / "city.gpkg")
    write_city_graph(helsinki_graph, path)
    data = ogr.Open(path)
    def fields(name):
        d = data.GetLayerByName(name).GetLayerDefn()
        return {d.GetFieldDefn(i).GetName() for i in range(d.GetFieldCount())}
    assert {"block_id", *FEATURE_NAMES, "n_buildings", "known"} <= fields("blocks")
    assert {"building_id", "block_id", "height", "height_source"} <= fields("buildings")
    assert {"src", "dst", "distance"} <= fields("block_edges")
    assert data.GetLayerByName("metadata").GetFeatureCount() >= 5


def test_known_and_unknown_empty_blocks(queens_window_graph):
    g = queens_window_graph
    n = g.n_buildings_per_block
    assert np.all(g.known[n > 0])
    reasons = set(np.array(g.known_reason)[n == 0])
    assert reasons <= {"landuse", "neighbours", "unmapped"}
