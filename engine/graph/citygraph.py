"""Stage 7: the ``prepare`` stage as a whole: sources read, blocks polygonised, buildings assigned,
features and edges computed, into one ``CityGraph`` (``graph_file`` writes and reads it)."""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from shapely.geometry import Polygon

from .. import __version__
from ..common.errors import InputError
from ..common.geometry import hull_rings, min_area_rects
from ..common.progress import ProgressCallback, silent
from ..common.runtime import collector_paused
from ..reading.source_data import ReadOptions, SourceData
from ..reading.sources import read_sources
from .adjacency import AdjacencyOptions, block_edges
from .assign import (KnownOptions, STRADDLE_SHARE, assign_to_faces, building_centroids, inside_shares,
                     known_blocks)
from .blocks import (BLOCK, BlockOptions, Faces, HUGE, SLIVER, SMALL, WATER, classify_faces, polygonise,
                     share_covered)
from .features import block_centroids, shape_features


#: the report's counts of features dropped for a coordinate that is not a finite number (``sources``)
NONFINITE_KEYS = ("roads_nonfinite_dropped", "buildings_nonfinite_dropped", "blocks_nonfinite_dropped",
                  "landuse_nonfinite_dropped")

#: the city graph file's format (``graph_file``), in its metadata
FORMAT_VERSION = "2"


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
    levels: Optional[np.ndarray] = None     # (k,) tagged storeys, nan where none; None: not known (format 1)
    building_attributes: Optional[List[Optional[str]]] = None   # (k,) JSON object text of the input's attributes
    attribute_fields: List[Tuple[str, str]] = field(default_factory=list)   # (name, kind) in the input's order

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
            **self.dropped(),
            **self.left_out(),
        }

    def report(self) -> Dict:
        """The file's ``report`` (counts of every skip and repair), {} where it has none."""
        try:
            report = json.loads(self.metadata.get("report") or "{}")
        except ValueError:
            return {}
        return report if isinstance(report, dict) else {}

    def left_out(self) -> Dict:
        """What prepare left out, from the report: ``buildings_outside_size_limits`` (buildings in faces
        smaller than --min-area or larger than --max-area: kept, in no block, never generated into), and
        where there were any, ``stray_features_dropped`` and ``stray_where`` (the largest groups: features,
        lon, lat and km from the main data)."""
        report, out = self.report(), {}
        if any(f"buildings_in_{s}_face" in report for s in (SMALL, HUGE)):
            out["buildings_outside_size_limits"] = sum(int(report.get(f"buildings_in_{s}_face", 0))
                                                       for s in (SMALL, HUGE))
        strays = report.get("stray_features_dropped", 0)
        if isinstance(strays, int) and strays > 0:
            out["stray_features_dropped"] = strays
            groups = report.get("stray_groups") or []
            out["stray_where"] = "; ".join(f"{g['features']} at {g['lon']:.3f},{g['lat']:.3f} ({g['km']:.0f} km)"
                                           for g in groups[:3] if isinstance(g, dict)) + \
                ("; ..." if len(groups) > 3 else "")
        return out

    def dropped(self) -> Dict[str, int]:
        """How many features of each kind were dropped for a coordinate that is not a finite number (NaN,
        infinite), from the file's report; only the kinds that lost any."""
        try:
            report = json.loads(self.metadata.get("report") or "{}")
        except ValueError:
            return {}
        return {key: int(report[key]) for key in NONFINITE_KEYS
                if isinstance(report, dict) and isinstance(report.get(key), (int, float)) and report[key] > 0}


def build_city_graph(data: SourceData, name: str, options: PrepareOptions = PrepareOptions(),
                     progress: ProgressCallback = silent) -> CityGraph:
    """Blocks, assignment, features and edges from the data read by ``read_sources``."""
    progress(0.30, "polygonising roads")
    report = dict(data.report)
    if data.blocks:
        face_polygons, at_edge = list(data.blocks), np.zeros(len(data.blocks), dtype=bool)
    else:
        face_polygons, at_edge = polygonise(data.roads(), options.blocks.close_boundary, options.blocks.snap_m,
                                            report)
    progress(0.45, "assigning buildings")
    centroids = building_centroids(data.buildings, data.building_rings)
    check_building_layers(data, centroids, face_polygons)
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
    for status in np.unique(faces.status):
        report[f"faces_{status}"] = int((faces.status == status).sum())
    report["buildings_in_no_face"] = int((face_of < 0).sum())
    dropped_face = (face_of >= 0) & (building_block < 0)
    report["buildings_in_dropped_face"] = int(dropped_face.sum())
    for status in (SMALL, HUGE, WATER, SLIVER):     # faces outside the size limits, water (slivers: never)
        report[f"buildings_in_{status}_face"] = int((faces.status[face_of[dropped_face]] == status).sum())
    attribute_fields = list(data.attribute_fields.items())
    metadata = {
        "format_version": FORMAT_VERSION,
        "engine_version": __version__,
        "name": name,
        "sources": json.dumps(data.files),
        "source_crs": data.source_crs,
        "working_crs": data.working_crs,
        "options": json.dumps(options.as_dict()),
        "report": json.dumps(report, sort_keys=True),
        "building_attribute_fields": json.dumps(attribute_fields, ensure_ascii=False),
    }
    return CityGraph(
        name=name, crs=data.working_crs, blocks=blocks, centroids=block_centres, features=features, at_edge=faces.at_edge[block_faces],
        known=known, known_reason=reason,
        green_share=green, buildings=list(data.buildings), building_block=building_block,
        heights=np.asarray(data.heights, dtype=float), height_sources=list(data.height_sources),
        building_source_ids=list(data.building_source_ids), inside_share=inside, edges=edges,
        edge_kind=edge_kind, metadata=metadata, levels=_per_building(data.levels, len(data.buildings), np.nan),
        building_attributes=list(_per_building(data.building_attributes, len(data.buildings), None)),
        attribute_fields=attribute_fields)


def _per_building(values: Sequence, n: int, missing) -> np.ndarray:
    """A per-building list of ``SourceData`` as an array of ``n`` (``missing`` where a reader gave none)."""
    if len(values) == n:
        return np.asarray(values, dtype=float if missing is not None else object)
    return np.full(n, missing, dtype=float if missing is not None else object)


def check_building_layers(data: SourceData, centroids: np.ndarray, faces: Sequence[Polygon]) -> None:
    """Refuse a building layer of which no building's centroid lies within the extent of the roads (of the
    given blocks): the likely cause is a layer in another CRS than it declares (or of another place)."""
    if not data.building_layers:
        return
    if data.blocks or data.road_extent is None:
        bounds = np.array([face.bounds for face in faces]).reshape(-1, 4)
        if len(bounds) == 0:
            return
        extent, what = (*bounds[:, :2].min(0), *bounds[:, 2:].max(0)), "blocks" if data.blocks else "roads"
    else:
        extent, what = data.road_extent, "roads"
    x0, y0, x1, y1 = extent
    for path, layer, crs, first, end in data.building_layers:
        c = centroids[first:end]
        if not ((c[:, 0] >= x0) & (c[:, 0] <= x1) & (c[:, 1] >= y0) & (c[:, 1] <= y1)).any():
            raise InputError(
                f"{path}: none of the {end - first} buildings of layer {layer!r} lies within the extent of the "
                f"{what} (x {x0:.0f} to {x1:.0f}, y {y0:.0f} to {y1:.0f} in {data.working_crs}): is the layer's "
                f"CRS ({crs}) the one its coordinates are in? (or does it cover another place?)")


@collector_paused()
def prepare(sources: Sequence[str], name: Optional[str] = None, blocks: Optional[str] = None,
            options: PrepareOptions = PrepareOptions(), progress: ProgressCallback = silent) -> CityGraph:
    """Read the sources and build the city graph (without writing it)."""
    progress(0.0, "reading sources")
    data = read_sources(sources, blocks=blocks, options=options.read)
    if blocks and not data.blocks:
        raise InputError(f"{blocks}: no block polygon read from it{_dropped_note(data, 'blocks')}")
    if not data.blocks and not data.road_wkb:
        raise InputError("no road lines found in the sources (empty layer, or no road of the chosen classes)"
                         + _dropped_note(data, "roads"))
    name = name or os.path.splitext(os.path.basename(sources[0] if sources else blocks))[0].split(".")[0]
    return build_city_graph(data, name, options, progress)


def _dropped_note(data: SourceData, what: str) -> str:
    """'; N dropped for ...' where features of ``what`` were dropped or skipped in reading, else ''."""
    counts = [(data.report.get(f"{what}_{key}", 0), why) for key, why in (
        ("nonfinite_dropped", "a coordinate that is not a finite number"),
        ("unreadable_skipped", "geometry that cannot be read or transformed"), ("empty_skipped", "no geometry"))]
    notes = [f"{n} with {why}" for n, why in counts if n]
    return f" (features dropped: {', '.join(notes)})" if notes else ""
