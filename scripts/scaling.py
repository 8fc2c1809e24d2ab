"""The scaling run: ``generate`` (T = 12, every block from roads) on real road networks of about 1 k, 5 k,
20 k and 50 k blocks, as whole processes, with wall time and peak memory (markdown on stdout): the peak
RSS of the largest process (GNU time) and the peak PSS of all its processes together (``generate`` decodes
in forked worker processes that share the parent's pages; sampled every 0.25 s).

Usage: /usr/bin/python3 scripts/scaling.py [--sizes 1k 5k 20k 50k]   (city graphs from make cities)
Sizes above one city's are real networks tiled side by side (each city graph moved east of the previous
one, 2 km apart, without edges between them): 20 k = Aleppo + Wuhan, 50 k = Aleppo twice, Wuhan, Douala,
Bucaramanga and Liege.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = {"1k": ["queens"], "5k": ["vancouver"], "20k": ["aleppo", "wuhan"],
         "50k": ["aleppo", "aleppo", "wuhan", "douala", "bucaramanga", "liege"]}
GAP_M = 2000.0
MEMORY_SAMPLES_S = 0.25


def tiled(graphs):
    """One city graph of ``graphs`` side by side (the first one's CRS; block and building ids renumbered)."""
    from shapely.affinity import translate
    from engine.citygraph import CityGraph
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


def main() -> int:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    import json
    from bench import timed
    from engine.citygraph import read_city_graph, write_city_graph
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES))
    args = parser.parse_args()
    print("| size | cities | blocks | buildings written | seconds | ms / block | peak RSS MB "
          "| peak PSS MB, all processes |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for size in args.sizes:
            graph = tiled([read_city_graph(str(ROOT / "out" / "cities" / f"{c}.gpkg")) for c in SIZES[size]])
            path = f"{folder}/{size}.gpkg"
            write_city_graph(graph, path)
            report = f"{folder}/{size}.json"
            wall, rss, together = timed([sys.executable, "-m", "engine", "generate", path, "-o",
                                         f"{folder}/{size}_out.gpkg", "--prior-fraction", "0", "--timings", report],
                                        every=MEMORY_SAMPLES_S)
            stages = json.load(open(report))
            print(f"| {size} | {' + '.join(SIZES[size])} | {graph.n_blocks} | {stages['buildings']} | {wall:.1f} | "
                  f"{1000 * wall / graph.n_blocks:.2f} | {rss:.0f} | {together:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
