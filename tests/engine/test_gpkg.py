"""GeoPackage writing (engine/common/gpkg.py): the same file content as OGR's own per-feature writing, a valid
packed R-tree that serves queries and later edits, and a file written completely or not at all."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest
from osgeo import ogr

from engine.common.gpkg import OGR_TYPES, add_layer, rtree_boxes, write_geopackage, write_records
from engine.common.polygon_store import wkb_at
from engine.reading.crs import srs_from_user

FIELDS = [("building_id", "int"), ("block_id", "int"), ("height", "real"), ("source", "str")]


def building_rows(graph):
    """Real Queens footprints as WKB with their ids; every eleventh block id is None and every seventh height
    NaN (both NULL in the file)."""
    for i in range(len(graph.buildings)):
        block = None if i % 11 == 0 else int(graph.building_block[i])
        height = float("nan") if i % 7 == 0 else float(graph.heights[i])
        yield wkb_at(graph.buildings, i), [i, block, height, graph.height_sources[i]]


def write_with_ogr(path, graph):
    """The reference: every feature through OGR's CreateFeature, OGR building its own R-tree."""
    dataset = ogr.GetDriverByName("GPKG").CreateDataSource(path)
    layer = dataset.CreateLayer("buildings", srs_from_user(graph.crs), ogr.wkbPolygon,
                                ["FID=fid", "GEOMETRY_NAME=geom", "SPATIAL_INDEX=YES"])
    for name, kind in FIELDS:
        layer.CreateField(ogr.FieldDefn(name, OGR_TYPES[kind]))
    dataset.StartTransaction()
    for wkb, row in building_rows(graph):
        feature = ogr.Feature(layer.GetLayerDefn())
        feature.SetGeometry(ogr.CreateGeometryFromWkb(wkb))
        for k, value in enumerate(row):
            if value is None or (isinstance(value, float) and value != value):
                feature.SetFieldNull(k)
            else:
                feature.SetField(k, value)
        layer.CreateFeature(feature)
    dataset.CommitTransaction()
    del dataset


def write_with_engine(path, graph, extra=()):
    def fill(dataset):
        write_records(add_layer(dataset, "buildings", srs_from_user(graph.crs), ogr.wkbPolygon, FIELDS),
                      building_rows(graph))
        for name, kind, records in extra:
            write_records(add_layer(dataset, name, srs_from_user(graph.crs) if kind != ogr.wkbNone else None, kind,
                                    [("key", "str")]), records)
    write_geopackage(path, fill)


def table(path, sql):
    with sqlite3.connect(path) as connection:
        return connection.execute(sql).fetchall()


def test_rows_blobs_extent_count_and_index_boxes_equal_ogr_s_own_writing(tmp_path, queens_window_graph):
    ours, reference = str(tmp_path / "ours.gpkg"), str(tmp_path / "ogr.gpkg")
    write_with_engine(ours, queens_window_graph)
    write_with_ogr(reference, queens_window_graph)
    n = len(queens_window_graph.buildings)
    assert n > 51 * 51                   # three levels of R-tree nodes
    rows = "SELECT fid, hex(geom), building_id, block_id, height, source FROM buildings ORDER BY fid"
    assert table(ours, rows) == table(reference, rows)
    assert table(ours, "SELECT count(*) FROM buildings WHERE block_id IS NULL")[0][0] == len(range(0, n, 11))
    unknown = np.isnan(np.asarray(queens_window_graph.heights, dtype=float))
    unknown[::7] = True
    assert table(ours, "SELECT count(*) FROM buildings WHERE height IS NULL")[0][0] == unknown.sum()
    boxes = "SELECT * FROM rtree_buildings_geom ORDER BY id"
    assert table(ours, boxes) == table(reference, boxes)          # SQLite's own float32 rounding of each box
    assert table(ours, "SELECT rtreecheck('rtree_buildings_geom')") == [("ok",)]
    # the root (node 1) holds the depth: leaves, one level of nodes above them, the root
    assert table(ours, "SELECT hex(substr(data, 1, 2)) FROM rtree_buildings_geom_node WHERE nodeno = 1") == [("0002",)]
    assert table(ours, "SELECT feature_count FROM gpkg_ogr_contents WHERE table_name = 'buildings'") == [(n,)]
    triggers = "SELECT name, sql FROM sqlite_master WHERE type = 'trigger' ORDER BY name"
    assert table(ours, triggers) == table(reference, triggers)
    datasets = ogr.Open(ours), ogr.Open(reference)
    a, b = (d.GetLayer("buildings") for d in datasets)
    assert a.GetFeatureCount() == b.GetFeatureCount() == n
    envelopes = np.array([ogr.CreateGeometryFromWkb(wkb_at(queens_window_graph.buildings, i)).GetEnvelope()
                          for i in range(n)])
    exact = (envelopes[:, 0].min(), envelopes[:, 1].max(), envelopes[:, 2].min(), envelopes[:, 3].max())
    stored = table(ours, "SELECT min_x, max_x, min_y, max_y FROM gpkg_contents WHERE table_name = 'buildings'")
    assert stored == [exact]
    # OGR reads (and writes) the extent with a unit or so in the last place of its own
    assert np.allclose(a.GetExtent(), exact, rtol=0, atol=1e-6) and np.allclose(b.GetExtent(), exact, rtol=0, atol=1e-6)


def test_the_packed_index_answers_window_queries_and_follows_later_edits(tmp_path, queens_window_graph):
    path = str(tmp_path / "ours.gpkg")
    write_with_engine(path, queens_window_graph)
    envelopes = np.array([ogr.CreateGeometryFromWkb(wkb_at(queens_window_graph.buildings, i)).GetEnvelope()
                          for i in range(len(queens_window_graph.buildings))])
    dataset = ogr.Open(path, 1)
    layer = dataset.GetLayer("buildings")
    x0, x1, y0, y1 = layer.GetExtent()
    for fx, fy in ((0.3, 0.3), (0.5, 0.6), (0.8, 0.2)):
        window = (x0 + fx * (x1 - x0), y0 + fy * (y1 - y0))
        window = (window[0], window[1], window[0] + 150.0, window[1] + 150.0)
        layer.SetSpatialFilterRect(*window)
        found = sorted(f.GetFID() - 1 for f in layer)
        square = ogr.CreateGeometryFromWkt(f"POLYGON(({window[0]} {window[1]},{window[2]} {window[1]},"
                                           f"{window[2]} {window[3]},{window[0]} {window[3]},{window[0]} {window[1]}))")
        near = np.flatnonzero((envelopes[:, 0] <= window[2]) & (envelopes[:, 1] >= window[0]) &
                              (envelopes[:, 2] <= window[3]) & (envelopes[:, 3] >= window[1]))
        expected = [int(i) for i in near if ogr.CreateGeometryFromWkb(
            wkb_at(queens_window_graph.buildings, int(i))).Intersects(square)]
        assert len(found) > 0 and found == expected
    layer.SetSpatialFilter(None)
    assert layer.DeleteFeature(1) == 0
    added = ogr.Feature(layer.GetLayerDefn())
    added.SetGeometry(ogr.CreateGeometryFromWkt(f"POLYGON(({x1 + 10} {y1 + 10},{x1 + 20} {y1 + 10},"
                                                f"{x1 + 20} {y1 + 20},{x1 + 10} {y1 + 10}))"))
    layer.CreateFeature(added)
    del layer, dataset
    assert table(path, "SELECT rtreecheck('rtree_buildings_geom')") == [("ok",)]
    assert table(path, "SELECT count(*) FROM rtree_buildings_geom") == table(path, "SELECT count(*) FROM buildings")
    reopened = ogr.Open(path)                       # held: a layer does not keep its dataset alive
    layer = reopened.GetLayer("buildings")
    layer.SetSpatialFilterRect(x1 + 5, y1 + 5, x1 + 25, y1 + 25)
    assert [f.GetFID() for f in layer] == [added.GetFID()]


def test_empty_null_quoted_small_and_attribute_layers(tmp_path, queens_window_graph):
    from shapely.geometry import Polygon
    path = str(tmp_path / "mixed.gpkg")
    footprint = queens_window_graph.buildings[0]
    raised = Polygon([(x, y, 12.0) for x, y in footprint.exterior.coords])
    write_with_engine(path, queens_window_graph, extra=[
        ("nothing", ogr.wkbPolygon, []), ("no_geometry", ogr.wkbPolygon, [(None, ["a"]), (None, ["b"])]),
        ('odd "name" x', ogr.wkbPolygon, [(Polygon().wkb, ["empty"]), (raised, ["3-d"])] +
         [(wkb_at(queens_window_graph.buildings, i), [str(i)]) for i in range(1, 20)]),
        ("notes", ogr.wkbNone, [(None, ["x"]), (None, [None])])])
    dataset = ogr.Open(path)
    counts = dict(table(path, "SELECT table_name, feature_count FROM gpkg_ogr_contents"))
    assert counts == {"buildings": len(queens_window_graph.buildings), "nothing": 0, "no_geometry": 2,
                      'odd "name" x': 21, "notes": 2}
    assert table(path, "SELECT rtreecheck('rtree_nothing_geom'), rtreecheck('rtree_no_geometry_geom'), "
                       "rtreecheck('rtree_odd \"name\" x_geom')") == [("ok", "ok", "ok")]
    # one leaf holds the small layer's 20 non-empty footprints: the root is that leaf (depth 0)
    node_table = 'rtree_odd "name" x_geom_node'.replace('"', '""')
    assert table(path, f'SELECT count(*), hex(substr(data, 1, 4)) FROM "{node_table}"') == [(1, "00000014")]
    odd = dataset.GetLayer('odd "name" x')
    features = {f.GetField("key"): f.GetGeometryRef().Clone() for f in odd}     # owned: the features go
    assert features["empty"].IsEmpty() and not features["3-d"].Is3D()      # layers are 2-D: flattened
    assert features["3-d"].ExportToWkb() == ogr.CreateGeometryFromWkb(footprint.wkb).ExportToWkb()
    assert [f.GetGeometryRef() is None for f in dataset.GetLayer("no_geometry")] == [True, True]
    assert [f.GetField("key") for f in dataset.GetLayer("notes")] == ["x", None]
    triggers = {name for (name,) in table(path, "SELECT name FROM sqlite_master WHERE type = 'trigger'")}
    for name in ("nothing", "no_geometry", 'odd "name" x'):
        assert {f"rtree_{name}_geom_insert", f"trigger_insert_feature_count_{name}"} <= triggers
    assert "trigger_insert_feature_count_notes" in triggers


def test_files_pass_gdal_s_geopackage_validator(tmp_path, queens_window_graph):
    """GDAL's own checker of the GeoPackage specification (extra checks on, warnings as errors) finds
    nothing in a written city graph: polygon, line and attribute layers, NULLs, a packed R-tree."""
    validator = pytest.importorskip("osgeo_utils.samples.validate_gpkg")
    from engine.graph.graph_file import write_city_graph
    path = str(tmp_path / "city.gpkg")
    write_city_graph(queens_window_graph, path)
    assert validator.check(path, abort_at_first_error=False, extra_checks=True, warning_msg=False,
                           warning_as_error=True) == []


def test_a_failing_record_leaves_no_file(tmp_path, queens_window_graph):
    path = tmp_path / "broken.gpkg"

    def records():
        yield wkb_at(queens_window_graph.buildings, 0), [0, 1, 2.0, "osm"]
        raise RuntimeError("the records ran out")

    def fill(dataset):
        write_records(add_layer(dataset, "buildings", None, ogr.wkbPolygon, FIELDS), records())

    with pytest.raises(RuntimeError):
        write_geopackage(str(path), fill)
    assert list(tmp_path.iterdir()) == []


def test_index_boxes_round_outward_like_sqlite():
    box = np.array([[0.1, 0.30000001, -1e6 - 0.1, 1e6 + 0.1], [-0.1, -0.05, 4505564.14816965, 4510648.7209209]])
    stored = rtree_boxes(box).astype(np.float64)
    assert np.all(stored[:, [0, 2]] <= box[:, [0, 2]]) and np.all(stored[:, [1, 3]] >= box[:, [1, 3]])
    with sqlite3.connect(":memory:") as connection:
        connection.execute("CREATE VIRTUAL TABLE t USING rtree(id, minx, maxx, miny, maxy)")
        connection.executemany("INSERT INTO t VALUES (?, ?, ?, ?, ?)", [(k, *row) for k, row in enumerate(box.tolist())])
        assert np.array_equal(np.array(connection.execute("SELECT minx, maxx, miny, maxy FROM t ORDER BY id").fetchall()),
                              stored)


def test_column_batches_give_what_get_field_gives(tmp_path, queens_window_graph):
    """The Arrow-stream reader (engine/reading/ogr_columns.py) on a file the engine wrote, against OGR's per-feature reading of the same file:
    values and their Python types, NULLs, feature ids and geometries, in batches and with a filter."""
    from engine.reading.ogr_columns import column_batches, read_columns
    path = str(tmp_path / "ours.gpkg")
    write_with_engine(path, queens_window_graph)
    dataset = ogr.Open(path)
    layer = dataset.GetLayer("buildings")
    names = [name for name, _ in FIELDS]
    expected = [([f.GetField(n) for n in names], f.GetFID(), f.GetGeometryRef().ExportToIsoWkb()) for f in layer]
    got = []
    for batch in column_batches(layer, as_objects=True):
        got.extend(([batch.columns[n][k] for n in names], int(batch.fids[k]), batch.geometries[k])
                   for k in range(len(batch.fids)))
    assert [(values, [type(v) for v in values], fid, geometry) for values, fid, geometry in got] == \
           [(values, [type(v) for v in values], fid, bytes(geometry)) for values, fid, geometry in expected]
    assert any(v[1] is None for v, _, _ in got) and any(v[2] is None for v, _, _ in got)
    layer.SetAttributeFilter("building_id < 100")
    layer.ResetReading()
    batches = list(column_batches(layer, ["height"]))
    assert [list(b.columns) for b in batches] == [["height"]] and len(batches[0].fids) == 100
    assert layer.GetLayerDefn().GetFieldCount() == len(FIELDS) and layer.GetNextFeature().GetField("source")
    layer.SetAttributeFilter(None)
    columns, geometries = read_columns(layer)
    assert columns["height"].dtype == float and np.isnan(columns["height"]).sum() > 0     # NULL: NaN
    assert columns["block_id"].dtype == float and columns["building_id"].dtype.kind == "i"
    assert np.array_equal(columns["building_id"], np.arange(len(expected)))
    assert len(geometries) == len(expected)

