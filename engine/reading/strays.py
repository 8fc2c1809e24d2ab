"""Stray features: those far from the main data (one road from another state), found on a coarse grid of
earth-centred cells and left out, with a report of what was dropped (docs/city-graph.md, "Stray features")."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np
from osgeo import osr

from ..common.errors import InputError
from ..common.geometry import outer_rings
from . import crs as crsmod
from .source_data import STRAY_CELL_KM, SourceData


#: vertices are taken to the nearest ``STRAY_ROUND_M`` (in the working CRS) before the grouping
STRAY_ROUND_M = 100.0
#: the stray groups the report describes (the largest first)
STRAY_GROUPS_REPORTED = 10
#: mean earth radius (km), for the earth-centred coordinates of the stray rule and its distances
EARTH_RADIUS_KM = 6371.0088


@dataclass
class Strays:
    """What ``find_strays`` found: per kind of ``FEATURE_KINDS`` a bool per feature (True: stray), the
    centre of the main data (lon, lat; None without data) and the groups of strays, the largest first."""

    masks: Dict[str, np.ndarray]
    centre_lonlat: Optional[Tuple[float, float]] = None
    groups: List[Dict[str, float]] = field(default_factory=list)   # features, lon, lat, km (to the centre)

    @property
    def count(self) -> int:
        return int(sum(int(m.sum()) for m in self.masks.values()))


def _feature_vertices(data: SourceData) -> Tuple[np.ndarray, np.ndarray, Dict[str, int]]:
    """Every vertex of every feature (roads' lines, the polygons' outer rings) as (n, 2) in the working CRS,
    the number of its feature counted over ``FEATURE_KINDS`` in turn, and where each kind's numbers start."""
    parts, owners, starts, number = [], [], {}, 0
    for kind in FEATURE_KINDS:
        items = getattr(data, kind)
        starts[kind] = number
        if not items:
            continue
        if kind == "road_wkb":
            counts = np.array([(len(line) - 9) // 16 for line in items], dtype=np.int64)
            xy = np.frombuffer(b"".join(line[9:9 + 16 * c] for line, c in zip(items, counts)), "<f8").reshape(-1, 2)
        else:
            rings = outer_rings(items)
            counts, xy = rings.counts, rings.xy
            if kind == "buildings":
                data.building_rings = rings
        parts.append(xy)
        owners.append(np.repeat(np.arange(number, number + len(items)), counts))
        number += len(items)
    starts["end"] = number
    if not parts:
        return np.zeros((0, 2)), np.zeros(0, np.int64), starts
    return np.concatenate(parts), np.concatenate(owners), starts


def _unique_rows(values: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The distinct rows of an (n, d) integer array (sorted) and each row's index among them; one integer
    key a row where the ranges allow (much faster than ``np.unique(axis=0)``)."""
    if len(values) == 0:
        return values.reshape(0, values.shape[1]), np.zeros(0, np.int64)
    low = values.min(0)
    span = values.max(0) - low + 1
    if np.prod(span.astype(float)) < 2.0 ** 62:
        key = np.zeros(len(values), np.int64)
        for k in range(values.shape[1]):
            key = key * span[k] + (values[:, k] - low[k])
        distinct, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        return values[first], inverse.reshape(-1)
    rows, inverse = np.unique(values, axis=0, return_inverse=True)
    return rows, inverse.reshape(-1)


def _earth_xyz(lonlat: np.ndarray) -> np.ndarray:
    """(n, 3) earth-centred coordinates in km of (lon, lat) in degrees, on a sphere."""
    lon, lat = np.radians(lonlat[:, 0]), np.radians(lonlat[:, 1])
    return EARTH_RADIUS_KM * np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def _lonlat_of_xyz(xyz: np.ndarray) -> Tuple[float, float]:
    """(lon, lat) in degrees of the direction of the mean of earth-centred points."""
    x, y, z = xyz.mean(0)
    return float(np.degrees(np.arctan2(y, x))), float(np.degrees(np.arctan2(z, np.hypot(x, y))))


def _to_lonlat(xy: np.ndarray, crs: str) -> np.ndarray:
    """(n, 2) lon, lat of points in ``crs``; NaN where the transformation fails (everywhere where there is
    none)."""
    try:
        to_wgs84 = osr.CoordinateTransformation(crsmod.srs_from_user(crs), crsmod.srs_from_user("EPSG:4326"))
    except (RuntimeError, InputError):
        return np.full((len(xy), 2), np.nan)
    try:
        out = np.array(to_wgs84.TransformPoints(xy.tolist()), dtype=float).reshape(-1, 3)[:, :2]
    except RuntimeError:                            # one point the transformation cannot map: one at a time
        out = np.full((len(xy), 2), np.nan)
        for i, (x, y) in enumerate(xy.tolist()):
            try:
                out[i] = to_wgs84.TransformPoint(x, y)[:2]
            except RuntimeError:
                pass
    out[~np.isfinite(out).all(1)] = np.nan
    return out


def find_strays(data: SourceData, cell_km: float = STRAY_CELL_KM) -> Strays:
    """The features that lie far from the main data (docs/city-graph.md, "Stray features").

    Every vertex of every road line and of every polygon's outer ring (buildings, land use, blocks), taken
    to the nearest ``STRAY_ROUND_M`` in the working CRS, goes on the earth (WGS 84 longitude and latitude
    on a sphere, so the rule holds anywhere, whatever the working CRS) into a cube of a grid of
    ``cell_km`` cubes in earth-centred coordinates; cubes that touch (26 neighbours) form groups. Each
    feature counts for the group of its first vertex; the group with the most features is the main data.
    A feature with a vertex outside the main group is stray, unless every feature of its layer (of any kind:
    ``SourceData.layer_ranges``) is: a layer that lies wholly elsewhere is a layer in another CRS than it
    declares, or of another place, and stays whole for the checks that refuse it. So a
    feature within ``cell_km`` of the main data is never stray, one more than 2 sqrt(3) ``cell_km`` from all
    of it always is."""
    xy, owner, starts = _feature_vertices(data)
    n = starts["end"]
    masks = {kind: np.zeros(len(getattr(data, kind)), dtype=bool) for kind in FEATURE_KINDS}
    if n == 0 or cell_km <= 0:
        return Strays(masks)
    rounded, point_of = _unique_rows(np.round(xy / STRAY_ROUND_M).astype(np.int64))
    xyz = _earth_xyz(_to_lonlat(rounded * STRAY_ROUND_M, data.working_crs))
    mapped = np.isfinite(xyz).all(1)
    if not mapped.any():                                           # no longitude and latitude: no rule
        return Strays(masks)
    cubes, cube_of = _unique_rows(np.floor(xyz[mapped] / cell_km).astype(np.int64))
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree
    pairs = cKDTree(cubes).query_pairs(1.0, p=np.inf, output_type="ndarray") if len(cubes) > 1 \
        else np.zeros((0, 2), np.int64)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(cubes), len(cubes)))
    n_groups, group_of_cube = connected_components(graph, directed=False)
    group = np.full(len(rounded), n_groups, dtype=np.int64)    # a point that cannot be mapped: a group alone
    group[mapped] = group_of_cube[cube_of]
    vertex_group = group[point_of]
    has_vertex = np.bincount(owner, minlength=n) > 0
    first = np.searchsorted(owner, np.arange(n))                 # owners ascend: each feature's first vertex
    feature_group = np.where(has_vertex, vertex_group[np.minimum(first, len(owner) - 1)], -1)
    sizes = np.bincount(feature_group[feature_group >= 0], minlength=n_groups + 1)
    main = int(np.argmax(sizes[:n_groups])) if n_groups else 0
    outside = np.bincount(owner, vertex_group != main, minlength=n) > 0
    layers: Dict[Tuple[str, str], List[slice]] = {}
    for kind, path, layer, start, end in data.layer_ranges:
        layers.setdefault((path, layer), []).append(slice(starts[kind] + start, starts[kind] + end))
    for spans in layers.values():                                  # a layer wholly elsewhere stays whole
        if all(outside[span].all() for span in spans):
            for span in spans:
                outside[span] = False
    for kind in FEATURE_KINDS:
        masks[kind] = outside[starts[kind]:starts[kind] + len(getattr(data, kind))].copy()
    in_main = group == main
    centre = _lonlat_of_xyz(xyz[in_main]) if in_main.any() else None
    groups = []
    if outside.any() and centre is not None:
        centre_xyz = _earth_xyz(np.array([centre]))[0]
        stray_vertex = outside[owner] & (vertex_group != main)
        for g in np.unique(vertex_group[stray_vertex]):
            members = np.unique(owner[stray_vertex & (vertex_group == g)])
            points = np.unique(point_of[stray_vertex & (vertex_group == g)])
            points = points[mapped[points]]
            where = _lonlat_of_xyz(xyz[points]) if len(points) else (math.nan, math.nan)
            angle = math.acos(float(np.clip(np.dot(_earth_xyz(np.array([where]))[0], centre_xyz)
                                            / EARTH_RADIUS_KM ** 2, -1.0, 1.0))) if len(points) else math.nan
            groups.append({"features": int(len(members)), "lon": round(where[0], 4), "lat": round(where[1], 4),
                           "km": round(EARTH_RADIUS_KM * angle, 1)})
        groups.sort(key=lambda g: (-g["features"], g["km"] if g["km"] == g["km"] else math.inf))
    return Strays(masks, centre, groups)


def drop_strays(data: SourceData, strays: Strays) -> None:
    """Leave the stray features out of ``data`` (every per-feature list, the layers' ranges, the roads'
    extent) and report them: ``{roads,buildings,landuse,blocks}_stray_dropped``, ``stray_features_dropped``
    and ``stray_groups`` (up to ``STRAY_GROUPS_REPORTED``: features, lon, lat, km from the main data's centre)."""
    if not strays.count:
        return
    per_building = ("buildings", "building_source_ids", "heights", "height_sources", "levels", "building_attributes")
    for kind in FEATURE_KINDS:
        mask = strays.masks[kind]
        if not mask.any():
            continue
        keep = ~mask
        lists = per_building if kind == "buildings" else (kind,)
        for name in lists:
            values = getattr(data, name)
            if len(values) == len(keep):
                setattr(data, name, [v for v, k in zip(values, keep) if k])
        kept_before = np.concatenate([[0], np.cumsum(keep)])
        data.layer_ranges = [(k, f, layer, int(kept_before[a]), int(kept_before[b])) if k == kind
                             else (k, f, layer, a, b) for k, f, layer, a, b in data.layer_ranges]
        if kind == "buildings":
            data.building_layers = [(f, layer, crs, int(kept_before[a]), int(kept_before[b]))
                                    for f, layer, crs, a, b in data.building_layers]
            rings = data.building_rings
            if rings is not None and len(rings.counts) == len(keep):
                from ..common.geometry import Rings
                data.building_rings = Rings(xy=rings.xy[np.repeat(keep, rings.counts)],
                                            offsets=np.concatenate([[0], np.cumsum(rings.counts[keep])]))
            present: set = set()                         # the attribute names only strays held go too
            for text in data.building_attributes:
                if text is not None:
                    present.update(json.loads(text))
            data.attribute_fields = {n: k for n, k in data.attribute_fields.items() if n in present}
        data.count(f"{STRAY_WORDS[kind]}_stray_dropped", int(mask.sum()))
    data.layer_ranges = [r for r in data.layer_ranges if r[4] > r[3]]
    data.building_layers = [r for r in data.building_layers if r[4] > r[3]]
    if strays.masks["road_wkb"].any():
        data.road_extent = None
        if data.road_wkb:
            xy = np.frombuffer(b"".join(line[9:] for line in data.road_wkb), "<f8").reshape(-1, 2)
            low, high = xy.min(0), xy.max(0)
            data.road_extent = (float(low[0]), float(low[1]), float(high[0]), float(high[1]))
    data.count("stray_features_dropped", strays.count)
    data.report["stray_groups"] = strays.groups[:STRAY_GROUPS_REPORTED]
    if strays.centre_lonlat is not None:
        data.report["main_data_centre"] = [round(v, 4) for v in strays.centre_lonlat]


#: the lists of ``SourceData`` whose features the stray rule looks at (``road_wkb``: one line each)
FEATURE_KINDS = ("road_wkb", "buildings", "green", "water", "blocks")
POLYGON_KINDS = FEATURE_KINDS[1:]
#: the report's word for each kind's strays (``{word}_stray_dropped``)
STRAY_WORDS = {"road_wkb": "roads", "buildings": "buildings", "green": "landuse", "water": "landuse",
               "blocks": "blocks"}
