"""Semantic manipulation, measured: block statistics of Queens generated from roads with super nodes from a
style city, at several strengths, beside the style city's own statistics (markdown on stdout).

Usage: /usr/bin/python3 studies/style_shift.py [--target queens] [--sources vancouver,liechtenstein]
       [--strengths 0,1,2,4,8] [--png docs/img/style_shift.png]   (city graphs from make cities, the shipped
       models)

The table it reproduces: docs/style.md, "Measured: Queens generated from its roads, styled by two other cities".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import numpy as np
    from engine.graph.graph_file import read_city_graph
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.generation.style import StyleSource
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import city_codes, load_gmae
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", default="queens")
    parser.add_argument("--sources", default="vancouver,liechtenstein")
    parser.add_argument("--strengths", default="0,1,2,4,8")
    parser.add_argument("--png", help="also draw each statistic against the strength")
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
    curves = {}
    for name in args.sources.split(","):
        other = read_city_graph(str(cities / f"{name}.gpkg"))
        source = StyleSource.from_codes(city_codes(other, bvae), occupied=other.n_buildings_per_block > 0)
        own = stats(other)
        print(f"| {name} (real, occupied blocks) | - | {own[0]:.1f} | {own[1]:.1f} | {own[2]:.1f} |")
        curves[name] = {"real": own, "points": []}
        for strength in (int(v) for v in args.strengths.split(",")):
            layout = complete_city(target, bvae, gmae,
                                   GenerationOptions(keep_existing=False, fill_open_space=True, prior_fraction=0.0,
                                                     seed=0, style_strength=strength, codes_from="bins"),
                                   style=source)
            g = stats(target, layout)
            curves[name]["points"].append((strength, *g))
            print(f"| {name} | {strength} | {g[0]:.1f} | {g[1]:.1f} | {g[2]:.1f} |", flush=True)
    if args.png:
        draw(curves, real, args.target, args.png)
    return 0


def draw(curves: dict, target_real: tuple, target: str, path: str) -> None:
    """One panel per statistic: the generated city against the strength, one line per style source, with
    each source's own value (dashed) and the target's (grey)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    labels = ("buildings / block", "coverage %", "mean height m")
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=100)
    for k, ax in enumerate(axes):
        for colour, (name, curve) in zip(("#1f77b4", "#d62728", "#2ca02c"), curves.items()):
            points = curve["points"]
            ax.plot([p[0] for p in points], [p[1 + k] for p in points], "o-", color=colour, label=f"styled by {name}")
            ax.axhline(curve["real"][k], color=colour, ls="--", lw=1, label=f"{name} (real)")
        ax.axhline(target_real[k], color="#888888", lw=1, label=f"{target} (real)")
        ax.set_xlabel("style strength (super nodes per block)")
        ax.set_title(labels[k], fontsize=10)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{target} generated from its roads, styled by other cities; © OpenStreetMap contributors",
                 fontsize=10)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
