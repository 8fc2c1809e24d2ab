"""Writing GeoPackages: atomically (complete or not at all), fast, NULL-aware.

OGR makes the file and its layers (tables, fields, spatial reference, R-tree index and its triggers) while
they are still empty; the rows then go in through SQLite in one transaction, with their geometries
assembled as GeoPackage blobs here (header, envelope, WKB) and the R-tree filled in bulk. OGR's own
per-feature path (a Python call per field and feature) took most of the writing time.
"""

from __future__ import annotations

import itertools
import sqlite3
import struct
from dataclasses import dataclass, field
from typing import Callable, Iterable, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import ogr, osr

from .errors import InputError
from .files import atomic_path

ogr.UseExceptions()

Field = Tuple[str, str]   # (name, "int" | "int64" | "real" | "str")
OGR_TYPES = {"int": ogr.OFTInteger, "int64": ogr.OFTInteger64, "real": ogr.OFTReal, "str": ogr.OFTString}
CASTS = {"int": int, "int64": int, "real": float, "str": str}   # each kind's Python value as SQLite stores it
_ENVELOPE_HEADER = struct.Struct("<2sBBi4d")   # "GP", version 0, flags, srs_id, minx, maxx, miny, maxy
_EMPTY_HEADER = struct.Struct("<2sBBi")
_LITTLE_ENDIAN, _XY_ENVELOPE, _EMPTY = 0x01, 0x02, 0x10   # GeoPackage blob flag bits


@dataclass
class LayerDraft:
    """A layer to write: its schema, and the records ``write_records`` gave it (read when the file is
    written)."""

    name: str
    srs: Optional[osr.SpatialReference]
    geometry_type: int
    fields: Sequence[Field]
    records: List[Iterable[Tuple[object, List]]] = field(default_factory=list)


@dataclass
class GeoPackageDraft:
    """What a ``write_geopackage`` fill adds: its layers, in order."""

    layers: List[LayerDraft] = field(default_factory=list)


def write_geopackage(path: str, fill: Callable[[GeoPackageDraft], None]) -> None:
    """Let ``fill`` add the layers (``add_layer``) and their records (``write_records``), write them to a
    temporary GeoPackage beside ``path`` and only then rename it onto ``path`` (``files.atomic_path``): the
    file is written completely or not at all."""
    draft = GeoPackageDraft()
    fill(draft)
    with atomic_path(path) as temporary:
        try:
            create_layers(temporary, draft.layers)
        except RuntimeError as err:                     # GDAL's (a full disk, a lost folder)
            raise InputError(f"{path}: could not be written ({err or 'the disk may be full'})") from err
        try:
            insert_records(temporary, draft.layers)
        except sqlite3.Error as err:                    # SQLite's (a full disk); a record's own error passes
            raise InputError(f"{path}: could not be written ({err})") from err


def add_layer(dataset: GeoPackageDraft, name: str, srs: Optional[osr.SpatialReference], geometry_type: int,
              fields: Sequence[Field]) -> LayerDraft:
    layer = LayerDraft(name, srs, geometry_type, list(fields))
    dataset.layers.append(layer)
    return layer


def write_records(layer: LayerDraft, records: Iterable[Tuple[object, List]]) -> None:
    """One feature per (geometry, row); a geometry is a shapely geometry, WKB bytes or None; a value None or
    NaN is NULL. Read when the file is written."""
    layer.records.append(records)


def create_layers(path: str, layers: Sequence[LayerDraft]) -> None:
    """The GeoPackage with every layer's table, fields and spatial index, and no rows."""
    dataset = ogr.GetDriverByName("GPKG").CreateDataSource(path)
    created = None
    for layer in layers:
        spatial = layer.geometry_type != ogr.wkbNone
        created = dataset.CreateLayer(layer.name, layer.srs, layer.geometry_type,
                                      ["FID=fid", "GEOMETRY_NAME=geom"] + (["SPATIAL_INDEX=YES"] if spatial else []))
        for field_name, kind in layer.fields:
            created.CreateField(ogr.FieldDefn(field_name, OGR_TYPES[kind]))
    del created, dataset  # OGR closes the file here


def insert_records(path: str, layers: Sequence[LayerDraft]) -> None:
    """Every layer's records into the tables ``create_layers`` made, in one transaction. The trigger that
    keeps the R-tree calls functions only OGR gives SQLite, and the one that counts features would update the
    count once a row: both are set aside while the rows go in (the R-tree and the count are written here) and
    restored as they were."""
    connection = sqlite3.connect(path, isolation_level=None)
    try:
        connection.execute("BEGIN")
        for layer in layers:
            insert_layer(connection, layer)
        connection.execute("COMMIT")
    finally:
        connection.close()


def insert_layer(connection: sqlite3.Connection, layer: LayerDraft) -> None:
    """One layer's rows (fids 1, 2, ... in the records' order), its R-tree, extent and feature count."""
    table = quoted(layer.name)
    geometry = connection.execute("SELECT column_name, srs_id FROM gpkg_geometry_columns WHERE table_name = ?",
                                  (layer.name,)).fetchone()
    set_aside = connection.execute(
        "SELECT name, sql FROM sqlite_master WHERE type = 'trigger' AND name IN (?, ?)",
        (f"trigger_insert_feature_count_{layer.name}",
         f"rtree_{layer.name}_{geometry[0]}_insert" if geometry else "")).fetchall()
    for name, _ in set_aside:
        connection.execute(f"DROP TRIGGER {quoted(name)}")
    columns = ["fid"] + ([geometry[0]] if geometry else []) + [name for name, _ in layer.fields]
    insert = (f"INSERT INTO {table} ({', '.join(map(quoted, columns))}) "
              f"VALUES ({', '.join('?' * len(columns))})")
    casts = [CASTS[kind] for _, kind in layer.fields]
    envelopes: List[Tuple[float, ...]] = []
    fids = [0]                                       # the last one written: the feature count

    def rows():
        for fid, (shape, values) in enumerate(itertools.chain.from_iterable(layer.records), 1):
            fids[0] = fid
            row = [fid]
            if geometry:
                blob, envelope = geopackage_blob(shape, geometry[1])
                row.append(blob)
                if envelope is not None:
                    envelopes.append((fid,) + envelope)
            row.extend(None if v is None or (isinstance(v, float) and v != v) else cast(v)
                       for cast, v in zip(casts, values))
            yield row

    connection.executemany(insert, rows())
    if geometry and envelopes:
        rows_and_boxes = np.array(envelopes)
        box = rows_and_boxes[:, 1:]
        write_rtree(connection, f"rtree_{layer.name}_{geometry[0]}", rows_and_boxes[:, 0].astype(np.int64), box)
        connection.execute("UPDATE gpkg_contents SET min_x = ?, min_y = ?, max_x = ?, max_y = ? WHERE table_name = ?",
                           (box[:, 0].min(), box[:, 2].min(), box[:, 1].max(), box[:, 3].max(), layer.name))
    connection.execute("UPDATE gpkg_ogr_contents SET feature_count = ? WHERE table_name = ?", (fids[0], layer.name))
    for _, sql in set_aside:
        connection.execute(sql)


#: an R-tree cell as SQLite stores it: the row id (or child node), then minx, maxx, miny, maxy as float32
_RTREE_CELL = np.dtype([("id", ">i8"), ("box", ">f4", (4,))])
#: SQLite's factors for rounding a coordinate to float32 away from or towards zero (rtree.c)
_ROUND_AWAY, _ROUND_TOWARDS = 1.0 + 1.0 / 8388608.0, 1.0 - 1.0 / 8388608.0


def rtree_boxes(box: np.ndarray) -> np.ndarray:
    """(n, 4) minx, maxx, miny, maxy as the float32 values SQLite's R-tree stores: minima rounded down,
    maxima up, as rtree.c does, so that every stored box holds its geometry."""
    box = np.asarray(box, dtype=np.float64)
    out = box.astype(np.float32)
    low, high = box[:, [0, 2]], box[:, [1, 3]]
    down = np.where(low < 0, _ROUND_AWAY, _ROUND_TOWARDS) * low
    up = np.where(high < 0, _ROUND_TOWARDS, _ROUND_AWAY) * high
    out[:, [0, 2]] = np.where(out[:, [0, 2]] > low, down.astype(np.float32), out[:, [0, 2]])
    out[:, [1, 3]] = np.where(out[:, [1, 3]] < high, up.astype(np.float32), out[:, [1, 3]])
    return out


def packed_groups(box: np.ndarray, capacity: int) -> List[np.ndarray]:
    """Sort-tile-recursive packing: the rows of ``box`` (n, 4) in groups of at most ``capacity``, by
    vertical slices of the centres' x, each cut along y."""
    centre_x, centre_y = box[:, 0] + box[:, 1], box[:, 2] + box[:, 3]
    nodes = -(-len(box) // capacity)
    per_slice = capacity * int(np.ceil(np.sqrt(nodes)))
    by_x = np.argsort(centre_x, kind="stable")
    groups = []
    for start in range(0, len(box), per_slice):
        part = by_x[start:start + per_slice]
        part = part[np.argsort(centre_y[part], kind="stable")]
        groups.extend(part[k:k + capacity] for k in range(0, len(part), capacity))
    return groups


def write_rtree(connection: sqlite3.Connection, name: str, ids: np.ndarray, box: np.ndarray) -> None:
    """Fill the (empty) R-tree ``name`` with ``ids`` and their boxes (n, 4: minx, maxx, miny, maxy) by
    writing its node tables directly, packed bottom up (one pass, instead of inserting row by row, which
    took most of the writing time). Nodes keep the size of the empty root SQLite made; the root is node 1
    and its first two bytes hold the tree's depth."""
    size = connection.execute(f"SELECT length(data) FROM {quoted(name + '_node')} WHERE nodeno = 1").fetchone()[0]
    capacity = (size - 4) // _RTREE_CELL.itemsize
    entries, boxes = np.asarray(ids, dtype=np.int64), rtree_boxes(box)
    levels: List[Tuple[List[np.ndarray], np.ndarray, np.ndarray]] = []    # (groups, their entries' ids, boxes)
    while True:
        groups = packed_groups(boxes, capacity) if len(entries) > capacity else [np.arange(len(entries))]
        levels.append((groups, entries, boxes))
        if len(groups) == 1:
            break
        entries = np.zeros(len(groups), dtype=np.int64)                    # numbered below
        boxes = np.array([[boxes[g, 0].min(), boxes[g, 1].max(), boxes[g, 2].min(), boxes[g, 3].max()]
                          for g in groups], dtype=np.float32)
    numbers, next_number = [], 2
    for depth, (groups, _, _) in enumerate(levels):                        # node numbers: the root is 1
        if depth == len(levels) - 1:
            numbers.append(np.array([1]))
        else:
            numbers.append(np.arange(next_number, next_number + len(groups)))
            next_number += len(groups)
    nodes, parents, leaf_of = [], [], []
    for depth, (groups, level_ids, level_boxes) in enumerate(levels):
        if depth > 0:
            level_ids = numbers[depth - 1]                                 # the children's node numbers
        for number, group in zip(numbers[depth], groups):
            cells = np.zeros(len(group), dtype=_RTREE_CELL)
            cells["id"], cells["box"] = level_ids[group], level_boxes[group]
            head = struct.pack(">HH", len(levels) - 1 if number == 1 else 0, len(group))
            nodes.append((int(number), (head + cells.tobytes()).ljust(size, b"\0")))
            if depth == 0:
                leaf_of.extend((int(i), int(number)) for i in level_ids[group])
            else:
                parents.extend((int(child), int(number)) for child in level_ids[group])
    for table in ("_node", "_rowid", "_parent"):
        connection.execute(f"DELETE FROM {quoted(name + table)}")
    connection.executemany(f"INSERT INTO {quoted(name + '_node')} (nodeno, data) VALUES (?, ?)", nodes)
    connection.executemany(f"INSERT INTO {quoted(name + '_rowid')} (rowid, nodeno) VALUES (?, ?)", leaf_of)
    connection.executemany(f"INSERT INTO {quoted(name + '_parent')} (nodeno, parentnode) VALUES (?, ?)", parents)


def geopackage_blob(shape, srs_id: int) -> Tuple[Optional[bytes], Optional[Tuple[float, float, float, float]]]:
    """A geometry (shapely, WKB bytes or None) as a GeoPackage blob, and its envelope (minx, maxx, miny,
    maxy; None when empty or NULL)."""
    if shape is None:
        return None, None
    data = shape if isinstance(shape, bytes) else shape.wkb
    parsed = ogr.CreateGeometryFromWkb(data)
    if parsed.Is3D() or parsed.IsMeasured():       # every layer is 2-D: flat, as ISO WKB (the standard's)
        parsed.FlattenTo2D()
        data = bytes(parsed.ExportToIsoWkb(ogr.wkbNDR))
    if parsed.IsEmpty():
        return _EMPTY_HEADER.pack(b"GP", 0, _LITTLE_ENDIAN | _EMPTY, srs_id) + data, None
    envelope = parsed.GetEnvelope()
    return _ENVELOPE_HEADER.pack(b"GP", 0, _LITTLE_ENDIAN | _XY_ENVELOPE, srs_id, *envelope) + data, envelope


def quoted(name: str) -> str:
    """An SQL identifier in double quotes."""
    return '"' + name.replace('"', '""') + '"'


def segment_wkb(a: np.ndarray, b: np.ndarray) -> bytes:
    """WKB of the 2-D line from a to b."""
    return b"\x01" + struct.pack("<II4d", 2, 2, a[0], a[1], b[0], b[1])
