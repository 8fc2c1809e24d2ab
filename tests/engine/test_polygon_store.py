"""Polygons held as WKB: the same bytes as shapely's, shapely objects only where read."""

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from engine.common.polygon_store import PolygonStore, polygon_wkb, polygon_wkb_rings, wkb_at
from engine.graph.graph_file import read_city_graph, write_city_graph


def test_wkb_from_coordinates_is_shapelys():
    outer = np.array([(605000.1, 4506000.2), (605010.7, 4506001.0), (605009.3, 4506012.9), (604999.0, 4506011.4)])
    hole = outer.mean(0) + (outer - outer.mean(0)) * 0.3
    assert polygon_wkb(outer) == Polygon(outer).wkb
    assert polygon_wkb(outer, [hole]) == Polygon(outer, [hole]).wkb
    closed = np.concatenate([outer, outer[:1]])                  # a ring already closed is not closed again
    assert polygon_wkb(closed) == Polygon(closed).wkb == Polygon(outer).wkb


def test_rings_read_back_from_wkb():
    courtyard = box(0, 0, 20, 10).difference(box(5, 3, 8, 6))
    rings = polygon_wkb_rings(courtyard.wkb)
    assert len(rings) == 2
    assert np.array_equal(rings[0], np.asarray(courtyard.exterior.coords))
    assert np.array_equal(rings[1], np.asarray(courtyard.interiors[0].coords))
    with pytest.raises(ValueError, match="polygon"):
        polygon_wkb_rings(courtyard.exterior.wkb)


def test_store_reads_shapely_and_writes_wkb_without_converting():
    square = box(0, 0, 2, 3)
    store = PolygonStore([square.wkb, square, None])
    assert len(store) == 3 and store[2] is None
    assert store[0].equals(square) and store[0] is store[0]        # made once
    assert store.wkb(0) == store.wkb(1) == square.wkb
    copy = PolygonStore()
    copy.append_from(store, 0)
    copy.append_from([square], 0)                                  # from a list: the object itself
    assert copy.wkb(0) == square.wkb and copy[1] is square and wkb_at([square], 0) == square.wkb


def test_city_graph_round_trip_keeps_every_geometry(queens_window_graph, tmp_path):
    first, second = tmp_path / "a.gpkg", tmp_path / "b.gpkg"
    write_city_graph(queens_window_graph, str(first))
    graph = read_city_graph(str(first))
    assert isinstance(graph.buildings, PolygonStore) and len(graph.buildings) == len(queens_window_graph.buildings)
    write_city_graph(graph, str(second))                          # WKB passes straight through
    again = read_city_graph(str(second))
    assert all(again.buildings.wkb(i) == graph.buildings.wkb(i) for i in range(len(graph.buildings)))
    assert all(again.blocks[i].equals(queens_window_graph.blocks[i]) for i in range(graph.n_blocks))
