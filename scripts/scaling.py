"""The scaling runs, as whole processes with wall time and peak memory (markdown on stdout): the peak RSS of
the largest process (GNU time) and the peak PSS of all its processes together (``generate`` decodes in
forked worker processes that share the parent's pages; sampled every 0.25 s).

Usage: /usr/bin/python3 scripts/scaling.py [--series mixed tiles] [--sizes 1k 5k 20k 50k]

``mixed``: ``generate`` (T = 12, every block from roads) on the city graphs of ``make cities`` of about
1 k, 5 k, 20 k and 50 k blocks; sizes above one city's are real networks tiled side by side (each city
graph moved east of the previous one, 2 km apart, without edges between them): 20 k = Aleppo + Wuhan, 50 k
= Aleppo twice, Wuhan, Douala, Bucaramanga and Liege. Its sizes differ in their cities as well as in size.

``tiles``: one city at every size, so that only the size changes. ``prepare``: Vancouver's OSM roads and
buildings (from the shared raw file, projected to UTM zone 10 N) copied 1, 4 and 10 times side by side into
one GeoPackage (5 k, 20 k, 50 k; 5 k, the one copy, runs whichever sizes are asked for). ``generate``: the
city graph that ``prepare`` made of one copy, tiled 1, 4 and 10 times as in ``mixed``, so that every copy
keeps its blocks' shape features (a city graph prepared from several copies has other ones: the distance to
the city centroid is relative to the whole extent, and its blocks get other layouts, 1.6 times the
buildings at 4 copies in a trial run).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import List

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RAW = ROOT.parent / "shared" / "data" / "raw"
SIZES = {"1k": ["queens"], "5k": ["vancouver"], "20k": ["aleppo", "wuhan"],
         "50k": ["aleppo", "aleppo", "wuhan", "douala", "bucaramanga", "liege"]}
TILE_SOURCE = "pelias-openstreetmap/vancouver_canada.osm.pbf"
TILE_CRS = "EPSG:32610"
TILE_LAYERS = ["lines", "multipolygons"]
TILES = {"5k": 1, "20k": 4, "50k": 10}
GAP_M = 2000.0
MEMORY_SAMPLES_S = 0.25


def tiled(graphs):
    """One city graph of ``graphs`` side by side (the first one's CRS; block and building ids renumbered)."""
    from shapely.affinity import translate
    from engine.graph.citygraph import CityGraph
    if len(graphs) == 1:
        return graphs[0]
    parts, x, blocks_before, buildings_before = [], 0.0, 0, 0
    for graph in graphs:
        bounds = np.array([b.bounds for b in graph.blocks])
        dx = x - bounds[:, 0].min()
        parts.append((graph, dx, blocks_before))
        x += bounds[:, 2].max() - bounds[:, 0].min() + GAP_M
        blocks_before += graph.n_blocks
        buildings_before += len(graph.buildings)
    first = graphs[0]
    return CityGraph(
        name="+".join(g.name for g in graphs), crs=first.crs,
        blocks=[translate(b, xoff=dx) for g, dx, _ in parts for b in g.blocks],
        centroids=np.concatenate([g.centroids + [dx, 0.0] for g, dx, _ in parts]),
        features=np.concatenate([g.features for g in graphs]), at_edge=np.concatenate([g.at_edge for g in graphs]),
        known=np.concatenate([g.known for g in graphs]), known_reason=[r for g in graphs for r in g.known_reason],
        green_share=np.concatenate([g.green_share for g in graphs]),
        buildings=[translate(b, xoff=dx) for g, dx, _ in parts for b in g.buildings],
        building_block=np.concatenate([np.where(g.building_block >= 0, g.building_block + off, -1)
                                       for g, _, off in parts]),
        heights=np.concatenate([g.heights for g in graphs]),
        height_sources=[h for g in graphs for h in g.height_sources],
        building_source_ids=[i for g in graphs for i in g.building_source_ids],
        inside_share=np.concatenate([g.inside_share for g in graphs]),
        edges=np.concatenate([g.edges + off for g, _, off in parts]),
        edge_kind=np.concatenate([g.edge_kind for g in graphs]), metadata=dict(first.metadata))


def tiled_source(projected: str, copies: int, path: str) -> None:
    """``copies`` of the GeoPackage ``projected`` side by side in one GeoPackage ``path``: copy k moved east
    by k times (its width + ``GAP_M``), every layer and field as it is."""
    from osgeo import gdal, ogr
    gdal.UseExceptions()
    dataset = ogr.Open(projected)
    extents = [dataset.GetLayerByName(name).GetExtent() for name in TILE_LAYERS]
    width = max(e[1] for e in extents) - min(e[0] for e in extents)
    del dataset
    for k in range(copies):
        gdal.VectorTranslate(path, projected, format="GPKG", accessMode="append" if k else None,
                             coordinateOperation=f"+proj=affine +xoff={k * (width + GAP_M):.3f}")


def generate_row(graph_file: str, folder: str, name: str) -> dict:
    """``generate --prior-fraction 0`` of ``graph_file`` as a whole process: seconds, memory, buildings."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from bench import timed
    report = f"{folder}/{name}_generate.json"
    wall, rss, together = timed([sys.executable, "-m", "engine", "generate", graph_file, "-o",
                                 f"{folder}/{name}_out.gpkg", "--prior-fraction", "0", "--timings", report],
                                every=MEMORY_SAMPLES_S)
    with open(report, encoding="utf-8") as stages:
        buildings = json.load(stages)["buildings"]
    return {"seconds": wall, "rss_mb": rss, "pss_mb": together, "buildings": buildings}


def ratio_line(rows: dict, what: str) -> None:
    """time(50k) / time(5k) of ``rows`` (size -> a row with ``seconds``), where both were run."""
    if "5k" in rows and "50k" in rows:
        large, small = rows["50k"]["seconds"], rows["5k"]["seconds"]
        print(f"\ntime(50k) / time(5k), {what}: {large / small:.2f} ({large:.2f} / {small:.2f} s)")


def mixed_series(sizes: List[str], folder: str) -> dict:
    from engine.graph.graph_file import read_city_graph, write_city_graph
    print("\n### Mixed cities: generate\n")
    print("| size | cities | blocks | buildings written | seconds | ms / block | peak RSS MB "
          "| peak PSS MB, all processes |")
    print("|---|---|---|---|---|---|---|---|")
    rows = {}
    for size in sizes:
        graph = tiled([read_city_graph(str(ROOT / "out" / "cities" / f"{c}.gpkg")) for c in SIZES[size]])
        path = f"{folder}/{size}.gpkg"
        write_city_graph(graph, path)
        row = rows[size] = dict(generate_row(path, folder, size), blocks=graph.n_blocks)
        print(f"| {size} | {' + '.join(SIZES[size])} | {graph.n_blocks} | {row['buildings']} | {row['seconds']:.1f} | "
              f"{1000 * row['seconds'] / graph.n_blocks:.2f} | {row['rss_mb']:.0f} | {row['pss_mb']:.0f} |",
              flush=True)
    ratio_line(rows, "generate")
    return rows


def tile_series(sizes: List[str], folder: str) -> dict:
    from osgeo import gdal, ogr
    from engine.graph.graph_file import read_city_graph, write_city_graph
    sys.path.insert(0, str(ROOT / "scripts"))
    from bench import timed
    gdal.UseExceptions()
    projected = f"{folder}/vancouver_utm.gpkg"
    gdal.PushErrorHandler("CPLQuietErrorHandler")       # the OSM driver's warnings on unclosed rings
    try:
        gdal.VectorTranslate(projected, str(RAW / TILE_SOURCE), format="GPKG", layers=TILE_LAYERS, dstSRS=TILE_CRS)
    finally:
        gdal.PopErrorHandler()
    print("\n### One city (Vancouver) tiled: prepare of the tiled OSM data, generate of the tiled city graph\n")
    print("| size | copies | prepare: blocks | buildings | seconds | ms / block | peak RSS MB | generate: blocks "
          "| buildings written | seconds | ms / block | peak RSS MB | peak PSS MB, all processes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows, one_copy = {}, None
    for size in ["5k"] + [s for s in sizes if s in TILES and s != "5k"]:     # the one copy first: the others tile it
        copies = TILES[size]
        source, prepared = f"{folder}/tiles_{size}.gpkg", f"{folder}/tiles_{size}_prepared.gpkg"
        tiled_source(projected, copies, source)
        wall, rss, _ = timed([sys.executable, "-m", "engine", "prepare", source, "--name", f"vancouver_x{copies}",
                              "-o", prepared, "--quiet"])
        written = ogr.Open(prepared)
        blocks = written.GetLayerByName("blocks").GetFeatureCount()
        buildings = written.GetLayerByName("buildings").GetFeatureCount()
        del written
        if copies == 1:                        # generated from the file prepare wrote
            one_copy = graph = read_city_graph(prepared)
            graph_file = prepared
        else:
            graph, graph_file = tiled([one_copy] * copies), f"{folder}/tiles_{size}_graph.gpkg"
            write_city_graph(graph, graph_file)
        made = generate_row(graph_file, folder, f"tiles_{size}")
        rows[size] = {"prepare": {"blocks": blocks, "seconds": wall, "rss_mb": rss},
                      "generate": dict(made, blocks=graph.n_blocks)}
        print(f"| {size} | {copies} | {blocks} | {buildings} | {wall:.1f} | {1000 * wall / blocks:.2f} | {rss:.0f} "
              f"| {graph.n_blocks} | {made['buildings']} | {made['seconds']:.1f} "
              f"| {1000 * made['seconds'] / graph.n_blocks:.2f} | {made['rss_mb']:.0f} | {made['pss_mb']:.0f} |",
              flush=True)
    for stage in ("prepare", "generate"):
        ratio_line({k: v[stage] for k, v in rows.items()}, stage)
    return rows


def main() -> int:
    sys.path.insert(0, str(ROOT))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--series", nargs="+", default=["mixed", "tiles"], choices=["mixed", "tiles"])
    parser.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        if "mixed" in args.series:
            mixed_series(args.sizes, folder)
        if "tiles" in args.series:
            tile_series(args.sizes, folder)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
