"""``codec-eval``: encode and decode every occupied block of a city graph and measure the round trip."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional

import numpy as np
from osgeo import ogr
from shapely.geometry import Polygon

from ..common.gpkg import GeoPackageDraft, add_layer, write_geopackage, write_records
from ..common.progress import ProgressCallback, silent
from ..footprints.codec import CodecConfig, F, SHAPES, decode_block, encode_block
from ..graph.citygraph import CityGraph
from ..reading.crs import srs_from_user
from .metrics import ReconstructionMetrics


#: blocks smaller than this (m2) count as tiny in the case statistics
TINY_BLOCK_M2 = 2000.0


@dataclass
class DecodedBuilding:
    block: int
    building: int       # index of the real building it encodes
    footprint: Polygon
    height: float
    shape: str


def evaluate_codec(graph: CityGraph, config: CodecConfig = CodecConfig(), progress: ProgressCallback = silent,
                   decoded: Optional[List[DecodedBuilding]] = None) -> Dict[str, float]:
    """The reconstruction metrics of the codec round trip over every occupied block.

    Where ``decoded`` is a list, the decoded buildings are appended to it.
    """
    metrics = ReconstructionMetrics()
    occupied = np.flatnonzero(graph.n_buildings_per_block > 0)
    dropped = n_buildings = 0
    cases = {"blocks_chord_axis": 0, "blocks_over_capacity": 0, "blocks_with_spilled_rows": 0,
             "buildings_spilled": 0, "blocks_tiny": 0}
    for step, b in enumerate(occupied):
        members = graph.buildings_of(b)
        real = [graph.buildings[i] for i in members]
        heights = graph.heights[members]
        encoded = encode_block(graph.blocks[b], real, heights, config)
        footprints, rec_heights, live = decode_block(encoded.frame, encoded.slots)
        matches = np.column_stack([encoded.building_of_slot[live], np.arange(len(live))])
        metrics.add_block(graph.blocks[b], real, heights, footprints, rec_heights, matches)
        dropped += len(encoded.dropped)
        n_buildings += len(members)
        cases["blocks_chord_axis"] += len(encoded.frame.axis.points) > 2
        cases["blocks_over_capacity"] += len(encoded.dropped) > 0
        cases["blocks_with_spilled_rows"] += encoded.spilled > 0
        cases["buildings_spilled"] += encoded.spilled
        cases["blocks_tiny"] += graph.blocks[b].area < TINY_BLOCK_M2
        if decoded is not None:
            for j, slot in enumerate(live):
                shape = SHAPES[int(round(encoded.slots[slot, F["shape"]]))]
                decoded.append(DecodedBuilding(int(b), int(members[encoded.building_of_slot[slot]]), footprints[j],
                                               float(rec_heights[j]), shape))
        progress((step + 1) / max(len(occupied), 1), f"block {step + 1}/{len(occupied)}")
    result = metrics.result()
    result.update(n_buildings=n_buildings, buildings_dropped=dropped,
                  buildings_dropped_pct=100.0 * dropped / max(n_buildings, 1),
                  grid=f"{config.rows}x{config.cols}", **cases)
    n = graph.n_buildings_per_block
    result["blocks_empty_known"] = int(((n == 0) & graph.known).sum())
    result["blocks_empty_unknown"] = int(((n == 0) & ~graph.known).sum())
    return result


def write_decoded(path: str, graph: CityGraph, decoded: List[DecodedBuilding]) -> None:
    """A GeoPackage with the decoded buildings (layer ``decoded``) beside the real ones (``real``)."""
    fields = [("building_id", "int"), ("block_id", "int"), ("height", "real"), ("shape", "str")]
    def fill(dataset: GeoPackageDraft) -> None:
        srs = srs_from_user(graph.crs)
        layer = add_layer(dataset, "decoded", srs, ogr.wkbPolygon, fields)
        write_records(layer, ((d.footprint, [d.building, d.block, d.height, d.shape]) for d in decoded))
        assigned = np.flatnonzero(graph.building_block >= 0)
        layer = add_layer(dataset, "real", srs, ogr.wkbPolygon, fields[:3])
        write_records(layer, ((graph.buildings[i], [int(i), int(graph.building_block[i]), float(graph.heights[i])])
                              for i in assigned))

    write_geopackage(path, fill)