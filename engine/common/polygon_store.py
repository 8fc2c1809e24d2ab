"""Polygons held as WKB and made shapely objects only when read.

Shapely 1.8 costs tens of microseconds per object, and a city has tens of thousands of buildings: reading
a city graph and writing a generated layout would spend seconds turning WKB into shapely objects and back
that nothing looks at (generation from roads never reads the real buildings; most generated footprints go
from the decoder's coordinates straight to the file). ``PolygonStore`` is a sequence of shapely geometries
to its readers that keeps WKB for the writers; ``polygon_wkb`` writes the WKB of a polygon's coordinate
arrays exactly as shapely would.
"""

from __future__ import annotations

import struct
from typing import Dict, Iterable, List, Optional, Sequence, Union

import numpy as np
from shapely import wkb
from shapely.geometry.base import BaseGeometry

Item = Union[bytes, BaseGeometry]


#: little-endian byte order mark and geometry type 3 (polygon)
POLYGON_HEADER = b"\x01" + struct.pack("<I", 3)


def polygon_wkb(outer: np.ndarray, holes: Sequence[np.ndarray] = ()) -> bytes:
    """Little-endian 2-D WKB of the polygon with rings ``outer`` and ``holes`` ((vertices, 2)): the bytes
    shapely's ``Polygon(outer, holes).wkb`` gives (a ring is closed unless its last vertex is its first)."""
    parts = [POLYGON_HEADER, struct.pack("<I", 1 + len(holes))]
    for ring in (outer, *holes):
        if ring[0, 0] != ring[-1, 0] or ring[0, 1] != ring[-1, 1]:
            ring = np.concatenate([ring, ring[:1]])
        parts.append(struct.pack("<I", len(ring)))
        parts.append(ring.astype("<f8", copy=False).tobytes())
    return b"".join(parts)


def polygon_wkb_rings(data: bytes) -> List[np.ndarray]:
    """The rings ((vertices, 2), closed) of a little-endian 2-D polygon's WKB (``polygon_wkb``'s layout)."""
    if data[:5] != POLYGON_HEADER:
        raise ValueError("not the WKB of a little-endian 2-D polygon")
    rings, offset = [], 9
    for _ in range(struct.unpack_from("<I", data, 5)[0]):
        count = struct.unpack_from("<I", data, offset)[0]
        rings.append(np.frombuffer(data, "<f8", 2 * count, offset + 4).reshape(count, 2))
        offset += 4 + 16 * count
    return rings


class PolygonStore(Sequence):
    """A list of geometries, each given as WKB or as a shapely object: ``store[i]`` is always shapely (made
    once, on first read), ``store.wkb(i)`` always bytes (no shapely object made for WKB items)."""

    def __init__(self, items: Iterable[Optional[Item]] = ()) -> None:
        self._items: List[Optional[Item]] = list(items)
        self._shapes: Dict[int, BaseGeometry] = {}

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        item = self._items[index]
        if not isinstance(item, bytes):
            return item
        index = index % len(self._items)
        if index not in self._shapes:
            self._shapes[index] = wkb.loads(item)
        return self._shapes[index]

    def wkb(self, index: int) -> Optional[bytes]:
        item = self._items[index]
        return item if item is None or isinstance(item, bytes) else item.wkb

    def append(self, item: Optional[Item]) -> None:
        self._items.append(item)

    def append_from(self, other: Sequence, index: int) -> None:
        """Append item ``index`` of ``other`` (a PolygonStore or a list) as it is held there: WKB stays WKB,
        a shapely object stays that object."""
        self._items.append(other._items[index] if isinstance(other, PolygonStore) else other[index])


def wkb_at(polygons: Sequence[BaseGeometry], index: int) -> Optional[bytes]:
    """The WKB of ``polygons[index]``, without making a shapely object where ``polygons`` holds WKB."""
    return polygons.wkb(index) if isinstance(polygons, PolygonStore) else polygons[index].wkb
