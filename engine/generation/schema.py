"""The fields of the layout files COHO writes for users, in one place for the command line and QGIS.

Every name has at most 10 characters, so that a Shapefile export keeps it as it is (docs/outputs.md has
the table of field, meaning and unit). Strings are short words; ``STRING_WIDTH`` is their width in a
Shapefile. After these fields a layout's buildings carry the kept buildings' input attributes under the
input's own names (``attribute_names``: a colliding name gets ``ATTRIBUTE_SUFFIX``; those names are the
input's, of any length).
"""

from __future__ import annotations

from typing import List, Sequence, Tuple

Field = Tuple[str, str]     # (name, "int" | "real" | "str")

#: the buildings layer of a layout: one row a building, kept or generated
BUILDING_FIELDS: List[Field] = [
    ("bldg_id", "int"),      # the building's number in this layout, 0 ..
    ("block_id", "int"),     # its block in the city graph (-1: it stands in no block)
    ("height", "real"),      # metres
    ("height_src", "str"),   # tagged, levels, predicted, nearby median, city median, block VAE, default; calibrated, typical height, generated
    ("source", "str"),       # prior (kept, in a block), unassigned (kept, in no block), generated
    ("source_id", "str"),    # a kept building's id in the input (OSM id, or its feature id); empty if generated
    ("confidence", "real"),  # 0-1: the GMAE's probability of the block's code (geometric mean over the code's
                             # dimensions); 1 for kept buildings
    ("step", "int"),         # the generation step that accepted its block (0: kept)
]
#: the blocks layer of a layout
BLOCK_FIELDS: List[Field] = [("block_id", "int"), ("generated", "int"), ("step", "int"), ("confidence", "real")]
#: width of the string fields in a Shapefile
STRING_WIDTH = 24
#: where an output building's height came from (``height_src``), by the city graph's ``height_source``
HEIGHT_SOURCES = {"height": "tagged", "building:height": "tagged", "levels": "levels", "missing": "missing"}

#: names an input attribute cannot keep in a layout's buildings layer (compared without regard to case, as
#: SQLite and Shapefiles compare them): COHO's fields, and the GeoPackage's feature id and geometry columns
RESERVED_NAMES: Tuple[str, ...] = tuple(name for name, _ in BUILDING_FIELDS) + ("fid", "geom")
#: appended to an input attribute's name that collides with a reserved name or with an earlier attribute
#: (``height`` -> ``height_input``; a second collision ``_input2``, then ``_input3``, ...)
ATTRIBUTE_SUFFIX = "_input"


def variant_layers(variant: int) -> Tuple[str, str]:
    """The (buildings, blocks) layer names of variant ``variant`` (1, 2, ...) of a layout file: ``buildings``
    and ``blocks`` for the first, ``buildings_2`` and ``blocks_2`` for the second, ..."""
    suffix = "" if variant == 1 else f"_{variant}"
    return f"buildings{suffix}", f"blocks{suffix}"


#: the longest field name a Shapefile (its dBASE table) keeps
SHAPEFILE_NAME_LENGTH = 10


def shapefile_names(names: Sequence[str], reserved: Sequence[str] = ()) -> List[str]:
    """Field names a Shapefile keeps as they are, for the fields ``names`` in order: a name of at most
    ``SHAPEFILE_NAME_LENGTH`` letters, digits and ``_`` is kept; in another, every other character becomes
    ``_`` and it is cut to its first 10; where that is taken (ignoring case; ``reserved`` are taken too),
    its end becomes ``_2``, ``_3``, ... (``building:levels`` -> ``building_l``, then ``building:lines`` ->
    ``building_2``). The layer's style carries each renamed field's input name as its alias."""
    taken = {name.lower() for name in reserved}
    out = []
    for name in names:
        stem = "".join(c if (c.isascii() and c.isalnum()) or c == "_" else "_" for c in name) or "field"
        candidate, k = stem[:SHAPEFILE_NAME_LENGTH], 1
        while candidate.lower() in taken:
            k += 1
            candidate = f"{stem[:SHAPEFILE_NAME_LENGTH - 1 - len(str(k))]}_{k}"
        taken.add(candidate.lower())
        out.append(candidate)
    return out


def attribute_names(names: Sequence[str]) -> List[str]:
    """The field name each input attribute gets in a layout, after ``BUILDING_FIELDS``: its own name, or with
    ``ATTRIBUTE_SUFFIX`` where that collides (ignoring case) with ``RESERVED_NAMES`` or with an attribute
    before it; an empty name is ``ATTRIBUTE_SUFFIX`` alone."""
    taken = {name.lower() for name in RESERVED_NAMES}
    out = []
    for name in names:
        candidate, k = name, 1
        while not candidate or candidate.lower() in taken:
            candidate = f"{name}{ATTRIBUTE_SUFFIX}{k if k > 1 else ''}"
            k += 1
        taken.add(candidate.lower())
        out.append(candidate)
    return out
