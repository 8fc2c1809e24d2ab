"""Stage 8: the canonical block codec, a block's buildings to a fixed-size slot grid and back.

Forward (``encode_block``):

1. Block frame: the block's minimum rotated rectangle (centre, long-side direction) maps world
   coordinates to a canonical frame with the long side on x.
2. Medial axis (``medial_axis``): every building centre becomes (s, t), arc length along the axis and
   signed offset across it; ``pos_x = 2 s / L - 1``, ``pos_y = 2 t / W`` (L axis length, W block width).
3. Footprint: its minimum-area rectangle; ``size_x``/``size_y`` are the sides nearer to along / across
   the local axis over L / W, ``rotation`` the angle to the local axis over 45 degrees (in [-1, 1)),
   ``fill`` the footprint area over the rectangle area, ``shape`` one of ``SHAPES``, ``height`` in metres
   (NaN where unknown).
4. Slots (``CodecConfig.rows`` x ``cols``): buildings are clustered into rows by their offset t (a new row
   where consecutive offsets differ by more than max(2 m, half the median depth); closest rows merged
   while there are more rows than grid rows), rows are placed on grid rows by their mean offset and
   buildings on columns by their position along the axis, both order-preserving. A row longer than the
   grid spills its outermost buildings into the next grid row, so a building is only lost when the block
   has more buildings than slots; then the smallest footprints are dropped first.

Inverse (``decode_block``) places each slot's shape template (area matched to ``fill``) back on the axis
and into world coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np
from shapely.geometry import Polygon

from ..common.geometry import exterior_rings, hull_rect, min_area_rects
from ..common.polygon_store import polygon_wkb
from .medial_axis import Axis, medial_axis

SLOT_FEATURES = ("exists", "pos_x", "pos_y", "size_x", "size_y", "rotation", "fill", "shape", "height")
SHAPES = ("rectangle", "l_corner_1", "l_corner_2", "l_corner_3", "l_corner_4", "courtyard")
F = {name: i for i, name in enumerate(SLOT_FEATURES)}
QUARTER = np.pi / 4.0


#: the ranges a grid may take (the command line's --rows / --cols, and a model file's codec on loading)
LIMITS = {"rows": (1, 64), "cols": (1, 256), "axis_samples": (2, 1024)}


@dataclass(frozen=True)
class CodecConfig:
    """Grid and axis choices; the defaults are measured in docs/codec.md (``LIMITS``: the accepted ranges)."""

    rows: int = 6
    cols: int = 40
    columns: str = "packed"         # packed: a row's buildings fill columns 0, 1, ... in order along the axis;
                                    # spread: each takes the column nearest its position along the axis
    axis_samples: int = 16
    straight_fill: float = 0.9
    rect_fill: float = 0.9          # a footprint this full of its rectangle is a rectangle
    l_notch: float = 0.15           # missing-corner depth (share of the short side) that makes an L
    courtyard_share: float = 0.05   # holes of this share of the footprint make a courtyard

    @property
    def slots(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class BlockFrame:
    """What it takes to map the canonical frame back to the world."""

    cx: float
    cy: float
    angle: float
    axis: Axis

    def to_canonical(self, xy: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.angle), np.sin(self.angle)
        d = xy - np.array([self.cx, self.cy])
        return np.column_stack([d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c])

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.angle), np.sin(self.angle)
        return np.column_stack([xy[:, 0] * c - xy[:, 1] * s + self.cx, xy[:, 0] * s + xy[:, 1] * c + self.cy])


@dataclass
class EncodedBlock:
    frame: BlockFrame
    slots: np.ndarray           # (rows * cols, len(SLOT_FEATURES)) float32
    building_of_slot: np.ndarray  # (rows * cols,) input building index, -1 for an empty slot
    dropped: np.ndarray         # input building indices that did not fit
    spilled: int = 0            # buildings moved to another grid row because their row was full


def block_frame(block: Polygon, config: CodecConfig = CodecConfig()) -> BlockFrame:
    rect = hull_rect(block)
    frame = BlockFrame(rect.cx, rect.cy, rect.angle, Axis(np.zeros((2, 2)), 0.0))
    xy = np.asarray(block.exterior.coords)[:, :2]
    canonical = Polygon(frame.to_canonical(xy), [frame.to_canonical(np.asarray(r.coords)[:, :2])
                                                  for r in block.interiors])
    axis = medial_axis(canonical, rect.length, rect.width, config.axis_samples, config.straight_fill)
    return BlockFrame(rect.cx, rect.cy, rect.angle, axis)


def spread(ideal: np.ndarray, capacity: int) -> np.ndarray:
    """Distinct, order-preserving indices in [0, capacity) as close as possible to sorted ``ideal``."""
    index = np.clip(np.asarray(ideal, dtype=int), 0, capacity - 1).copy()
    for k in range(1, len(index)):
        index[k] = max(index[k], index[k - 1] + 1)
    for k in range(len(index) - 1, -1, -1):
        index[k] = min(index[k], capacity - (len(index) - k))
    return index


def cluster_rows(t: np.ndarray, depth: np.ndarray, rows: int) -> List[np.ndarray]:
    """Building indices grouped into at most ``rows`` rows by offset, rows in increasing offset."""
    order = np.argsort(t, kind="stable")
    gap_limit = max(2.0, 0.5 * float(np.median(depth))) if len(depth) else 2.0
    groups: List[List[int]] = [[int(order[0])]] if len(order) else []
    for previous, current in zip(order[:-1], order[1:]):
        if t[current] - t[previous] > gap_limit:
            groups.append([])
        groups[-1].append(int(current))
    while len(groups) > rows:
        means = np.array([t[g].mean() for g in groups])
        k = int(np.argmin(np.diff(means)))
        groups[k:k + 2] = [groups[k] + groups[k + 1]]
    return [np.array(g) for g in groups]


def assign_slots(pos_x: np.ndarray, pos_y: np.ndarray, t: np.ndarray, depth: np.ndarray,
                 config: CodecConfig) -> Tuple[np.ndarray, np.ndarray, int]:
    """Grid row and column of each building (at most rows * cols of them), and how many spilled."""
    groups = cluster_rows(t, depth, config.rows)
    ideal = np.round((np.array([pos_y[g].mean() for g in groups]) + 1.0) / 2.0 * (config.rows - 1))
    placed = spread(ideal, config.rows)
    members: List[List[int]] = [[] for _ in range(config.rows)]
    for row, group in zip(placed, groups):
        members[row].extend(group.tolist())
    home = {i: row for row, items in enumerate(members) for i in items}
    for k in range(config.rows - 1):                       # spill upwards: largest offsets move on
        if len(members[k]) > config.cols:
            ordered = sorted(members[k], key=lambda i: t[i])
            members[k], members[k + 1] = ordered[:config.cols], members[k + 1] + ordered[config.cols:]
    for k in range(config.rows - 1, 0, -1):                # then downwards for what is left at the top
        if len(members[k]) > config.cols:
            ordered = sorted(members[k], key=lambda i: t[i])
            excess = len(members[k]) - config.cols
            members[k], members[k - 1] = ordered[excess:], members[k - 1] + ordered[:excess]
    row_of, col_of = np.zeros(len(t), int), np.zeros(len(t), int)
    for row, items in enumerate(members):
        if not items:
            continue
        items = sorted(items, key=lambda i: (pos_x[i], t[i]))
        if config.columns == "packed":
            cols = np.arange(len(items))
        else:
            cols = spread(np.round((pos_x[items] + 1.0) / 2.0 * (config.cols - 1)), config.cols)
        row_of[items], col_of[items] = row, cols
    return row_of, col_of, int(sum(row_of[i] != r for i, r in home.items()))


def _point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n_points,) distance of each point to the nearest of the segments a[i] -> b[i]."""
    d = b - a
    length2 = np.maximum((d * d).sum(1), 1e-18)
    rel = points[:, None, :] - a[None]
    along = np.clip((rel * d[None]).sum(-1) / length2[None], 0.0, 1.0)
    foot = a[None] + along[..., None] * d[None]
    return np.hypot(*(points[:, None, :] - foot).transpose(2, 0, 1)).min(axis=1)


def shape_class(building: Polygon, ring: np.ndarray, centre: np.ndarray, angle: float, sx: float, sy: float,
                fill: float, config: CodecConfig) -> int:
    """Index into SHAPES: rectangle, L missing corner 1-4 (of the local frame), or courtyard."""
    holes = sum(Polygon(r).area for r in building.interiors)
    if holes >= config.courtyard_share * building.area:
        return 5
    if fill >= config.rect_fill:
        return 0
    c, s = np.cos(angle), np.sin(angle)
    u, v = np.array([c, s]), np.array([-s, c])
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.5
    corners = centre + signs[:, :1] * sx * u + signs[:, 1:] * sy * v
    distance = _point_segment_distance(corners, ring, np.roll(ring, -1, axis=0))
    k = int(np.argmax(distance))
    return 1 + k if distance[k] >= config.l_notch * min(sx, sy) else 0


UNIT_SQUARE = np.array([(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)])


def template(shape: int, fill: float) -> np.ndarray:
    """Unit-square footprint template (x along, y across, in [-0.5, 0.5]) whose area is ``fill``: the
    rectangle with chamfered corners (a diamond below fill 0.5), an L (corner ``shape`` cut out) or, for a
    courtyard (5), the full square that ``courtyard_hole`` cuts. One footprint of ``templates``."""
    ((_, outlines),) = templates(np.array([shape]), np.array([fill]))
    return outlines[0]


def courtyard_hole(fill: float) -> np.ndarray:
    """Centred square hole of the unit template whose removal leaves area ``fill``."""
    return courtyard_holes(np.array([fill]))[0]


def courtyard_holes(fills: np.ndarray) -> np.ndarray:
    """(k, 4, 2) ``courtyard_hole`` of each fill."""
    h = np.minimum(np.sqrt(np.maximum(1.0 - np.clip(np.asarray(fills, float), 0.05, 1.0), 0.0)), 0.9) / 2.0
    return np.stack([np.column_stack([-h, -h]), np.column_stack([-h, h]), np.column_stack([h, h]),
                     np.column_stack([h, -h])], 1)


def encode_block(block: Polygon, buildings: Sequence[Polygon], heights: np.ndarray,
                 config: CodecConfig = CodecConfig()) -> EncodedBlock:
    """The block's buildings as a (rows * cols, features) slot grid."""
    frame = block_frame(block, config)
    n = len(buildings)
    slots = np.zeros((config.slots, len(SLOT_FEATURES)), dtype=np.float32)
    of_slot = np.full(config.slots, -1, dtype=np.int64)
    if n == 0:
        return EncodedBlock(frame, slots, of_slot, np.zeros(0, dtype=np.int64))
    rings = exterior_rings(buildings)
    rects = min_area_rects(rings)
    areas = np.array([b.area for b in buildings])
    keep = np.argsort(-areas, kind="stable")[: config.slots]
    dropped = np.setdiff1d(np.arange(n), keep)
    keep = np.sort(keep)
    axis = frame.axis
    centre = frame.to_canonical(rects[keep, :2])
    s, t, tangent = axis.to_axis(centre)
    length, width = max(axis.length, 1e-9), max(axis.width, 1e-9)
    relative = np.mod(rects[keep, 2] - frame.angle - tangent + np.pi / 2.0, np.pi) - np.pi / 2.0
    across = np.abs(relative) >= QUARTER                     # the long side runs across the axis
    rotation = np.where(across, relative - np.sign(relative) * np.pi / 2.0, relative)
    along_m = np.where(across, rects[keep, 4], rects[keep, 3])
    across_m = np.where(across, rects[keep, 3], rects[keep, 4])
    pos_x, pos_y = 2.0 * s / length - 1.0, 2.0 * t / width
    row, col, spilled = assign_slots(pos_x, pos_y, t, across_m, config)
    fill = np.clip(areas[keep] / np.maximum(rects[keep, 3] * rects[keep, 4], 1e-12), 0.0, 1.0)
    for j, i in enumerate(keep):
        world_angle = frame.angle + tangent[j] + rotation[j]
        ring = rings.xy[rings.offsets[i]:rings.offsets[i + 1]]
        shape = shape_class(buildings[i], ring, rects[i, :2], world_angle, along_m[j], across_m[j], fill[j], config)
        slot = row[j] * config.cols + col[j]
        slots[slot] = (1.0, pos_x[j], pos_y[j], along_m[j] / length, across_m[j] / width,
                       rotation[j] / QUARTER, fill[j], shape, heights[i])
        of_slot[slot] = i
    return EncodedBlock(frame, slots, of_slot, dropped, spilled)


def templates(shapes: np.ndarray, fills: np.ndarray) -> List[Tuple[np.ndarray, np.ndarray]]:
    """The unit templates of many footprints (see ``template``): groups (indices, (k, vertices, 2) outlines)
    of equal vertex count, fills clipped to [0.05, 1]."""
    fills = np.clip(np.asarray(fills, dtype=float), 0.05, 1.0)
    shapes = np.asarray(shapes, dtype=int)
    groups = []
    rect = np.flatnonzero(((shapes < 1) | (shapes > 5)) & (fills >= 0.5))
    if len(rect):
        a = np.sqrt((1.0 - fills[rect]) / 2.0)
        lo, hi, m, p = -0.5 + a, 0.5 - a, np.full_like(a, -0.5), np.full_like(a, 0.5)
        outline = np.stack([np.column_stack(xy) for xy in ((lo, m), (hi, m), (p, lo), (p, hi), (hi, p), (lo, p),
                                                             (m, hi), (m, lo))], 1)
        groups.append((rect, outline))
    diamond = np.flatnonzero(((shapes < 1) | (shapes > 5)) & (fills < 0.5))
    if len(diamond):
        unit = np.array([(0, -0.5), (0.5, 0), (0, 0.5), (-0.5, 0)])
        groups.append((diamond, unit[None] * np.sqrt(fills[diamond] / 0.5)[:, None, None]))
    for k in range(4):                                   # L: corner k cut out by a c x c notch
        chosen = np.flatnonzero(shapes == k + 1)
        if len(chosen):
            c = np.minimum(np.sqrt(1.0 - fills[chosen]), 0.95)[:, None]
            corner, before, after = UNIT_SQUARE[k], UNIT_SQUARE[k - 1], UNIT_SQUARE[(k + 1) % 4]
            notch = np.stack([corner + (before - corner) * c, corner + (before - corner) * c + (after - corner) * c,
                              corner + (after - corner) * c], 1)
            keep = np.broadcast_to(UNIT_SQUARE[None], (len(chosen), 4, 2))
            groups.append((chosen, np.concatenate([keep[:, :k], notch, keep[:, k + 1:]], 1)))
    court = np.flatnonzero(shapes == 5)
    if len(court):
        groups.append((court, np.broadcast_to(UNIT_SQUARE[None], (len(court), 4, 2)).copy()))
    return groups


@dataclass
class DecodedRings:
    """The decoded footprints of a block as coordinate arrays (before any shapely object is made)."""

    outers: List[np.ndarray]        # (vertices, 2) world outline of each footprint, not closed
    holes: Dict[int, List[np.ndarray]]  # courtyard holes by footprint index
    heights: np.ndarray
    live: np.ndarray                # slot index of each footprint

    def polygons(self) -> List[Polygon]:
        return [Polygon(outer, self.holes.get(j, [])) for j, outer in enumerate(self.outers)]

    def wkb(self, j: int) -> bytes:
        """Footprint ``j`` as WKB, the bytes of ``polygons()[j].wkb`` without making the polygon."""
        return polygon_wkb(self.outers[j], self.holes.get(j, []))


def decode_block(frame: BlockFrame, slots: np.ndarray) -> Tuple[List[Polygon], np.ndarray, np.ndarray]:
    """World footprints, heights and slot indices of the existing slots (``exists`` > 0.5)."""
    rings = decode_block_rings(frame, slots)
    return rings.polygons(), rings.heights, rings.live


def isotonic(y: np.ndarray) -> np.ndarray:
    """The non-decreasing sequence nearest to ``y`` in least squares (pool adjacent violators)."""
    sums, counts = [], []
    for value in y:
        sums.append(float(value))
        counts.append(1)
        while len(sums) > 1 and sums[-2] / counts[-2] > sums[-1] / counts[-1]:
            total, count = sums.pop(), counts.pop()
            sums[-1] += total
            counts[-1] += count
    return np.repeat(np.array(sums) / np.array(counts), counts)


def row_gaps(first: np.ndarray, second: np.ndarray, offset: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """For pairs of rectangles in the block's frame, ``first`` and ``second`` (pairs, 3): length along their
    own axis, depth, angle to the block's axis; the second ``offset`` across the axis from the first: the
    interval of distances along the axis, from the first's centre to the second's, at which they overlap
    (empty, low >= high, where they pass each other at any distance). Exact for rectangles, by
    the separating-axis theorem: along each of the four side normals n the rectangles overlap while
    |d n_x + offset n_y| is at most the sum of their half extents on n; they overlap for the distances d
    in the intersection of those four intervals."""
    low = np.full(len(offset), -np.inf)
    high = np.full(len(offset), np.inf)
    # numpy's cosine of a strided column came out a last bit apart between calls on copies of the same
    # numbers (never for a contiguous one; docs/performance.md): contiguous angles only
    angles = [np.ascontiguousarray(r[:, 2]) for r in (first, second)]
    for angle in (angles[0], angles[0] + np.pi / 2, angles[1], angles[1] + np.pi / 2):
        nx, ny = np.cos(angle), np.sin(angle)
        reach = sum(np.abs(np.cos(angle - phi)) * r[:, 0] / 2 + np.abs(np.sin(angle - phi)) * r[:, 1] / 2
                    for r, phi in zip((first, second), angles))
        flat = np.abs(nx) < 1e-9                       # a normal across the axis: overlap at every d or none
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (-reach - offset * ny) / nx, (reach - offset * ny) / nx
        apart = flat & (np.abs(offset * ny) >= reach)        # side by side across: touching is no overlap
        low = np.where(flat, np.where(apart, np.inf, low), np.maximum(low, np.minimum(a, b)))
        high = np.where(flat, np.where(apart, -np.inf, high), np.minimum(high, np.maximum(a, b)))
    return low, high


def separate_row_neighbours(s: np.ndarray, t: np.ndarray, rectangles: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Positions along the axis ``s`` moved as little as possible (least squares) so that neighbours of the
    same grid ``row`` do not overlap: each (``rectangles`` (n, 3): length, depth, angle to the axis) at least
    past the far end of its ``row_gaps`` interval from the one before it; sizes and offsets ``t`` are kept.
    Neighbours are taken in order along the axis: two that pass each other (or lie short of their overlap)
    end the run, so the two around them are not tested against each other."""
    s = s.copy()
    order = np.lexsort((s, row))                       # by row, then along the axis
    low, high = row_gaps(rectangles[order[:-1]], rectangles[order[1:]], np.diff(t[order]))
    gap = np.maximum(high, 0.0)
    linked = (row[order[:-1]] == row[order[1:]]) & (low < high) & (np.diff(s[order]) >= low)
    # runs of linked neighbours; in s - offset (offset: the gaps summed along the run) a run must not decrease
    for run in np.split(np.arange(len(order)), np.flatnonzero(~linked) + 1):
        if len(run) > 1 and np.any(np.diff(s[order[run]]) < gap[run[:-1]]):
            offset = np.concatenate([[0.0], np.cumsum(gap[run[:-1]])])
            s[order[run]] = isotonic(s[order[run]] - offset) + offset
    return s


def decode_block_rings(frame: BlockFrame, slots: np.ndarray, separate_cols: int = 0) -> DecodedRings:
    """``decode_block`` as coordinate arrays; with ``separate_cols`` (the grid's columns) overlapping
    neighbours of a grid row are moved apart along the axis (``separate_row_neighbours``)."""
    live = np.flatnonzero(slots[:, F["exists"]] > 0.5)
    if len(live) == 0:
        return DecodedRings([], {}, np.zeros(0), live)
    axis = frame.axis
    length, width = max(axis.length, 1e-9), max(axis.width, 1e-9)
    v = slots[live].astype(float)
    s = (v[:, F["pos_x"]] + 1.0) / 2.0 * length
    t = v[:, F["pos_y"]] * width / 2.0
    sx, sy = v[:, F["size_x"]] * length, v[:, F["size_y"]] * width
    if separate_cols:
        rectangles = np.column_stack([sx, sy, v[:, F["rotation"]] * QUARTER])
        s = separate_row_neighbours(s, t, rectangles, live // separate_cols)
    centre, tangent = axis.from_axis(s, t)
    angle = tangent + v[:, F["rotation"]] * QUARTER
    c, sn = np.cos(angle), np.sin(angle)
    wc, ws = np.cos(frame.angle), np.sin(frame.angle)
    shapes = np.rint(v[:, F["shape"]]).astype(int)

    def place(index: np.ndarray, unit: np.ndarray) -> np.ndarray:
        """(k, vertices, 2) unit outlines scaled, rotated and moved to their slots, then to the world."""
        x, y = unit[..., 0] * sx[index, None], unit[..., 1] * sy[index, None]
        cx = x * c[index, None] - y * sn[index, None] + centre[index, 0, None]
        cy = x * sn[index, None] + y * c[index, None] + centre[index, 1, None]
        return np.stack([cx * wc - cy * ws + frame.cx, cx * ws + cy * wc + frame.cy], -1)

    outers: List[np.ndarray] = [np.zeros((0, 2))] * len(live)
    for index, unit in templates(shapes, v[:, F["fill"]]):
        for j, ring in zip(index, place(index, unit)):
            outers[j] = ring
    holes: dict = {}
    court = np.flatnonzero(shapes == 5)
    if len(court):
        holes = {int(j): [ring] for j, ring in zip(court, place(court, courtyard_holes(v[court, F["fill"]])))}
    return DecodedRings(outers, holes, v[:, F["height"]], live)
