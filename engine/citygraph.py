"""Stage 7: the ``prepare`` stage as a whole, and the city graph GeoPackage it writes.

File format (``FORMAT_VERSION``), one GeoPackage per city, in the working (metric) CRS:

* ``blocks`` (polygon): ``block_id``, ``s_aspect``, ``s_area``, ``s_convexity``, ``s_centroid_dist``,
  ``at_edge`` (1 where the data extent, not a road, bounds it), ``n_buildings``, ``known`` (1 / 0), ``known_reason``, ``green_share``;
* ``buildings`` (polygon): ``building_id``, ``block_id`` (NULL if in no block), ``height`` (m, NULL if
  unknown), ``height_source``, ``source_id``, ``inside_share``;
* ``block_edges`` (line between centroids): ``src``, ``dst``, ``distance`` (m), ``kind``;
* ``metadata`` (table): ``key``, ``value`` rows: format version, name, sources, CRSs, options, report.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from osgeo import ogr
from shapely.geometry import Polygon

from . import __version__
from .adjacency import AdjacencyOptions, block_edges
from .assign import (KnownOptions, STRADDLE_SHARE, assign_to_faces, building_centroids, inside_shares,
                           known_blocks)
from .blocks import BLOCK, SLIVER, SMALL, BlockOptions, Faces, classify_faces, polygonise, share_covered
from .crs import srs_from_user
from .gpkg import GeoPackageDraft, add_layer, segment_wkb, write_geopackage, write_records
from .errors import InputError
from .features import FEATURE_NAMES, block_centroids, shape_features
from .geometry import hull_rings, min_area_rects
from .ogr_columns import read_columns
from .polygon_store import PolygonStore, wkb_at
from .progress import ProgressCallback, silent
from .runtime import collector_paused
from .sources import ReadOptions, SourceData, read_sources

FORMAT_VERSION = "1"


@dataclass(frozen=True)
class PrepareOptions:
    """All the choices of ``prepare``; each has a documented default."""

    read: ReadOptions = ReadOptions()
    blocks: BlockOptions = BlockOptions()
    adjacency: AdjacencyOptions = AdjacencyOptions()
    known: KnownOptions = KnownOptions()

    def as_dict(self) -> Dict:
        return asdict(self)


@dataclass
class CityGraph:
    """A city as the paper's canonical graph: blocks with s_i, their buildings, and block edges."""

    name: str
    crs: str
    blocks: Sequence[Polygon]       # a list, or a PolygonStore when read from a file
    centroids: np.ndarray           # (n, 2) block centroids
    features: np.ndarray            # (n, 4) s_i
    at_edge: np.ndarray             # (n,) bool: bounded by the data extent, not by roads alone
    known: np.ndarray               # (n,) bool
    known_reason: List[str]
    green_share: np.ndarray         # (n,)
    buildings: Sequence[Polygon]
    building_block: np.ndarray      # (k,) block index or -1
    heights: np.ndarray             # (k,) metres, nan if unknown
    height_sources: List[str]
    building_source_ids: List[str]
    inside_share: np.ndarray        # (k,)
    edges: np.ndarray               # (m, 2) block indices, i < j
    edge_kind: np.ndarray           # (m,) str
    metadata: Dict[str, str] = field(default_factory=dict)

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    @property
    def n_buildings_per_block(self) -> np.ndarray:
        assigned = self.building_block[self.building_block >= 0]
        return np.bincount(assigned, minlength=self.n_blocks)

    @property
    def edge_distance(self) -> np.ndarray:
        c = self.centroids
        return np.hypot(*(c[self.edges[:, 0]] - c[self.edges[:, 1]]).T) if len(self.edges) else np.zeros(0)

    def buildings_of(self, block: int) -> np.ndarray:
        """Indices of the buildings assigned to ``block``."""
        return np.flatnonzero(self.building_block == block)

    def summary(self) -> Dict[str, float]:
        n = self.n_buildings_per_block
        assigned = int((self.building_block >= 0).sum())
        return {
            "blocks": self.n_blocks,
            "occupied_blocks": int((n > 0).sum()),
            "known_blocks": int(self.known.sum()),
            "buildings": len(self.buildings),
            "buildings_assigned": assigned,
            "assigned_pct": 100.0 * assigned / max(len(self.buildings), 1),
            "buildings_straddling": int(((self.inside_share < STRADDLE_SHARE) & (self.building_block >= 0)).sum()),
            "edges": len(self.edges),
            "edges_bridged": int((self.edge_kind == "bridged").sum()),
        }


def build_city_graph(data: SourceData, name: str, options: PrepareOptions = PrepareOptions(),
                     progress: ProgressCallback = silent) -> CityGraph:
    """Blocks, assignment, features and edges from the data read by ``read_sources``."""
    progress(0.30, "polygonising roads")
    if data.blocks:
        face_polygons, at_edge = list(data.blocks), np.zeros(len(data.blocks), dtype=bool)
    else:
        face_polygons, at_edge = polygonise(data.roads(), options.blocks.close_boundary)
    progress(0.45, "assigning buildings")
    centroids = building_centroids(data.buildings)
    face_of = assign_to_faces(face_polygons, centroids)
    occupied = np.bincount(face_of[face_of >= 0], minlength=len(face_polygons)) > 0
    progress(0.55, "classifying faces")
    if data.blocks:
        rects = min_area_rects(hull_rings(face_polygons))
        faces = Faces(face_polygons, rects, np.full(len(face_polygons), BLOCK), at_edge)
    else:
        faces = classify_faces(face_polygons, at_edge, occupied, data.water, options.blocks)
    is_block = faces.is_block
    if not is_block.any():
        raise InputError(f"none of the {len(face_polygons)} faces the roads enclose is a city block "
                         f"(between {options.blocks.min_area_m2:g} and {options.blocks.max_area_m2:g} m2)")
    progress(0.65, "finding adjacent blocks")
    bridgeable = np.isin(faces.status, [SLIVER, SMALL])
    face_edges, edge_kind = block_edges(face_polygons, is_block, bridgeable, options.adjacency)
    block_faces = np.flatnonzero(is_block)
    block_index = np.full(len(face_polygons), -1)
    block_index[block_faces] = np.arange(len(block_faces))
    blocks = [face_polygons[i] for i in block_faces]
    edges = block_index[face_edges] if len(face_edges) else np.zeros((0, 2), np.int64)
    building_block = np.where(face_of >= 0, block_index[np.maximum(face_of, 0)], -1)
    progress(0.75, "block features")
    block_centres = block_centroids(blocks)
    features = shape_features(blocks, faces.rects[block_faces], block_centres)
    inside = inside_shares(blocks, data.buildings, building_block)
    green = share_covered(blocks, data.green)
    n_buildings = np.bincount(building_block[building_block >= 0], minlength=len(blocks))
    known, reason = known_blocks(n_buildings, green, edges, options.known)
    report = dict(data.report)
    for status in np.unique(faces.status):
        report[f"faces_{status}"] = int((faces.status == status).sum())
    report["buildings_in_no_face"] = int((face_of < 0).sum())
    report["buildings_in_dropped_face"] = int(((face_of >= 0) & (building_block < 0)).sum())
    metadata = {
        "format_version": FORMAT_VERSION,
        "engine_version": __version__,
        "name": name,
        "sources": json.dumps(data.files),
        "source_crs": data.source_crs,
        "working_crs": data.working_crs,
        "options": json.dumps(options.as_dict()),
        "report": json.dumps(report, sort_keys=True),
    }
    return CityGraph(
        name=name, crs=data.working_crs, blocks=blocks, centroids=block_centres, features=features, at_edge=faces.at_edge[block_faces],
        known=known, known_reason=reason,
        green_share=green, buildings=list(data.buildings), building_block=building_block,
        heights=np.asarray(data.heights, dtype=float), height_sources=list(data.height_sources),
        building_source_ids=list(data.building_source_ids), inside_share=inside, edges=edges,
        edge_kind=edge_kind, metadata=metadata)


@collector_paused()
def prepare(sources: Sequence[str], name: Optional[str] = None, blocks: Optional[str] = None,
            options: PrepareOptions = PrepareOptions(), progress: ProgressCallback = silent) -> CityGraph:
    """Read the sources and build the city graph (without writing it)."""
    progress(0.0, "reading sources")
    data = read_sources(sources, blocks=blocks, options=options.read)
    if not data.blocks and not data.road_wkb:
        raise InputError("no road lines found in the sources (empty layer, or no road of the chosen classes)")
    name = name or os.path.splitext(os.path.basename(sources[0] if sources else blocks))[0].split(".")[0]
    return build_city_graph(data, name, options, progress)


# ---------------------------------------------------------------------------------------------------- file

#: Field schemas of the three layers as (name, "int" | "real" | "str"); shared by every writer.
BLOCK_FIELDS: List[Tuple[str, str]] = [("block_id", "int")] + [(n, "real") for n in FEATURE_NAMES] + [
    ("at_edge", "int"), ("n_buildings", "int"), ("known", "int"), ("known_reason", "str"), ("green_share", "real")]
BUILDING_FIELDS: List[Tuple[str, str]] = [("building_id", "int"), ("block_id", "int"), ("height", "real"),
                                          ("height_source", "str"), ("source_id", "str"), ("inside_share", "real")]
EDGE_FIELDS: List[Tuple[str, str]] = [("src", "int"), ("dst", "int"), ("distance", "real"), ("kind", "str")]


def block_records(graph: CityGraph) -> Iterator[Tuple[bytes, List]]:
    """(geometry, row in BLOCK_FIELDS order) of every block."""
    n_buildings = graph.n_buildings_per_block
    for i in range(graph.n_blocks):
        yield wkb_at(graph.blocks, i), [i, *map(float, graph.features[i]), int(graph.at_edge[i]), int(n_buildings[i]),
                                int(graph.known[i]), graph.known_reason[i], float(graph.green_share[i])]


def building_records(graph: CityGraph) -> Iterator[Tuple[bytes, List]]:
    """(geometry, row in BUILDING_FIELDS order) of every building; block_id None where unassigned."""
    for i in range(len(graph.buildings)):
        block = int(graph.building_block[i])
        yield wkb_at(graph.buildings, i), [i, block if block >= 0 else None, float(graph.heights[i]), graph.height_sources[i],
                         graph.building_source_ids[i], float(graph.inside_share[i])]


def edge_records(graph: CityGraph) -> Iterator[Tuple[bytes, List]]:
    """(WKB line between the centroids, row in EDGE_FIELDS order) of every edge."""
    centres, distance = graph.centroids, graph.edge_distance
    for (i, j), d, kind in zip(graph.edges, distance, graph.edge_kind):
        yield segment_wkb(centres[i], centres[j]), [int(i), int(j), float(d), str(kind)]


@collector_paused()
def write_city_graph(graph: CityGraph, path: str) -> None:
    """Write the city graph GeoPackage atomically: completely, or not at all."""
    def fill(dataset: GeoPackageDraft) -> None:
        srs = srs_from_user(graph.crs)
        for name, kind, fields, records in (("blocks", ogr.wkbPolygon, BLOCK_FIELDS, block_records(graph)),
                                            ("buildings", ogr.wkbPolygon, BUILDING_FIELDS, building_records(graph)),
                                            ("block_edges", ogr.wkbLineString, EDGE_FIELDS, edge_records(graph))):
            write_records(add_layer(dataset, name, srs, kind, fields), records)
        meta = add_layer(dataset, "metadata", None, ogr.wkbNone, [("key", "str"), ("value", "str")])
        write_records(meta, ((None, [k, v]) for k, v in graph.metadata.items()))

    write_geopackage(path, fill)


def _read_layer(dataset, name: str, path: str) -> Tuple[Dict[str, np.ndarray], List[Optional[bytes]]]:
    """The columns and the WKB geometries of a layer of the file (``ogr_columns.read_columns``)."""
    layer = dataset.GetLayerByName(name)
    if layer is None:
        raise InputError(f"{path}: not a COHO city graph file (no {name!r} layer); make one with 'prepare'")
    return read_columns(layer)


def read_city_graph(path: str) -> CityGraph:
    """Read a city graph GeoPackage written by ``write_city_graph``."""
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    try:
        dataset = ogr.Open(path, 0)
    except RuntimeError as err:
        raise InputError(f"{path}: not a GeoPackage GDAL can read ({err})") from err
    if dataset is None:
        raise InputError(f"{path}: not a GeoPackage GDAL can read")
    meta, _ = _read_layer(dataset, "metadata", path)
    metadata = dict(zip(meta.get("key", []), meta.get("value", [])))
    if metadata.get("format_version") != FORMAT_VERSION:
        raise InputError(f"{path}: city graph format {metadata.get('format_version')!r}, "
                         f"this engine reads {FORMAT_VERSION!r}; prepare the city again")
    block, blocks = _read_layer(dataset, "blocks", path)
    order = np.argsort(block["block_id"], kind="stable")
    block = {k: v[order] for k, v in block.items()}
    blocks = PolygonStore(blocks[i] for i in order)
    features = np.column_stack([block[n].astype(float) for n in FEATURE_NAMES]).reshape(-1, 4)
    building, buildings = _read_layer(dataset, "buildings", path)
    order = np.argsort(building["building_id"], kind="stable")
    building = {k: v[order] for k, v in building.items()}
    buildings = PolygonStore(buildings[i] for i in order)   # made shapely only where read
    edge, _ = _read_layer(dataset, "block_edges", path)
    edges = np.column_stack([edge["src"], edge["dst"]]).astype(np.int64).reshape(-1, 2)
    srs = dataset.GetLayerByName("blocks").GetSpatialRef()
    crs = metadata.get("working_crs") or (srs.ExportToWkt() if srs else "")

    def numbers(column: np.ndarray, default: float, dtype) -> np.ndarray:
        values = column.astype(float)
        return np.where(np.isnan(values), default, values).astype(dtype)

    def texts(column: np.ndarray, default: str) -> List[str]:
        return [default if v is None else v for v in column]

    return CityGraph(
        name=metadata.get("name", ""), crs=crs, blocks=blocks, centroids=block_centroids(blocks), features=features,
        at_edge=numbers(block["at_edge"], 0, bool), known=numbers(block["known"], 0, bool),
        known_reason=texts(block["known_reason"], ""), green_share=numbers(block["green_share"], 0.0, float),
        buildings=buildings, building_block=numbers(building["block_id"], -1, np.int64),
        heights=numbers(building["height"], np.nan, float),
        height_sources=texts(building["height_source"], "missing"),
        building_source_ids=texts(building["source_id"], ""),
        inside_share=numbers(building["inside_share"], 1.0, float),
        edges=edges, edge_kind=np.array(texts(edge["kind"], ""), dtype=str).reshape(-1), metadata=metadata)
