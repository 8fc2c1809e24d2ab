"""Semantic manipulation, measured: block statistics of Queens generated from roads with super nodes from a
style city, at several strengths, beside the style city's own statistics (markdown on stdout).

Usage: /usr/bin/python3 scripts/style_shift.py [--target queens] [--sources vancouver,liechtenstein]
       [--strengths 0,2,4,8]   (city graphs from make cities, the shipped models)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import numpy as np
    from engine.citygraph import read_city_graph
    from engine.layout import complete_city
    from engine.style import StyleSource
    from engine.train_bvae import load_model
    from engine.train_gmae import city_codes, load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", default="queens")
    parser.add_argument("--sources", default="vancouver,liechtenstein")
    parser.add_argument("--strengths", default="0,2,4,8")
    args = parser.parse_args()
    bvae = load_model(str(ROOT / "resources/models/bvae.pt"))
    gmae = load_gmae(str(ROOT / "resources/models/gmae.pt"))
    cities = ROOT / "out" / "cities"
    target = read_city_graph(str(cities / f"{args.target}.gpkg"))

    def stats(graph, layout=None):
        """Mean over blocks: buildings, built share of the block (%), mean height (m)."""
        if layout is None:
            occupied = np.flatnonzero(graph.n_buildings_per_block > 0)
            count = graph.n_buildings_per_block[occupied]
            cover = [sum(graph.buildings[i].area for i in graph.buildings_of(b)) / graph.blocks[b].area for b in occupied]
            height = graph.heights[np.isin(graph.building_block, occupied)]
        else:
            blocks = np.array(layout.block)
            count = np.bincount(blocks, minlength=graph.n_blocks)[layout.generated_blocks]
            areas = np.bincount(blocks, weights=[f.area for f in layout.footprints], minlength=graph.n_blocks)
            cover = areas[layout.generated_blocks] / np.array([graph.blocks[b].area for b in layout.generated_blocks])
            height = np.array(layout.height)
        return float(np.mean(count)), 100.0 * float(np.mean(cover)), float(np.nanmean(height))

    print("| style source | strength | buildings / block | coverage % | mean height m |")
    print("|---|---|---|---|---|")
    real = stats(target)
    print(f"| {args.target} (real, occupied blocks) | - | {real[0]:.1f} | {real[1]:.1f} | {real[2]:.1f} |")
    for name in args.sources.split(","):
        other = read_city_graph(str(cities / f"{name}.gpkg"))
        source = StyleSource.from_codes(city_codes(other, bvae), occupied=other.n_buildings_per_block > 0)
        own = stats(other)
        print(f"| {name} (real, occupied blocks) | - | {own[0]:.1f} | {own[1]:.1f} | {own[2]:.1f} |")
        for strength in (int(v) for v in args.strengths.split(",")):
            layout = complete_city(target, bvae, gmae, keep_existing=False, prior_fraction=0.0, seed=0,
                                   style=source, style_strength=strength)
            g = stats(target, layout)
            print(f"| {name} | {strength} | {g[0]:.1f} | {g[1]:.1f} | {g[2]:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
