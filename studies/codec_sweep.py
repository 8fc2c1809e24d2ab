"""Codec round trip of prepared cities over several slot grids, as a markdown table.

Usage: /usr/bin/python3 studies/codec_sweep.py [--cities out/cities] [--grids 4x30,5x40,6x40,8x40] NAME ...

The table it reproduces: docs/codec.md, "Design choices: the grid".
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("buildings_dropped_pct", "count_err_pct", "pos_err_pct", "geom_err_pct", "coverage_err_pct",
        "overlap_pct", "out_block_pct", "real_overlap_pct", "real_out_block_pct")
CASES = ("n_blocks", "n_buildings", "blocks_chord_axis", "blocks_tiny", "blocks_over_capacity",
         "blocks_with_spilled_rows", "buildings_spilled", "buildings_dropped", "blocks_empty_known",
         "blocks_empty_unknown")


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.graph.graph_file import read_city_graph
    from engine.footprints.codec import CodecConfig
    from engine.evaluation.codec_eval import evaluate_codec
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="+")
    parser.add_argument("--cities", default=str(ROOT / "out" / "cities"))
    parser.add_argument("--grids", default="4x30,5x40,6x40,8x40")
    parser.add_argument("--json", help="write every result to this file")
    args = parser.parse_args()
    grids = [tuple(int(v) for v in g.split("x")) for g in args.grids.split(",")]
    results = {}
    for name in args.names:
        graph = read_city_graph(os.path.join(args.cities, f"{name}.gpkg"))
        for rows, cols in grids:
            results[f"{name} {rows}x{cols}"] = evaluate_codec(graph, CodecConfig(rows=rows, cols=cols))
    print("| city | grid | " + " | ".join(KEYS) + " |")
    print("|---" * (len(KEYS) + 2) + "|")
    for label, r in results.items():
        print(f"| {label.replace(' ', ' | ')} | " + " | ".join(f"{r[k]:.2f}" for k in KEYS) + " |")
    print()
    print("| city | grid | " + " | ".join(CASES) + " |")
    print("|---" * (len(CASES) + 2) + "|")
    for label, r in results.items():
        print(f"| {label.replace(' ', ' | ')} | " + " | ".join(str(r[k]) for k in CASES) + " |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
