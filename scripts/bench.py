"""Benchmarks as a table: codec and block VAE throughput on real Queens blocks (writes bench.json).

Usage: /usr/bin/python3 scripts/bench.py [--city out/cities/queens.gpkg] [--model resources/models/bvae.pt]
Times are wall-clock seconds on this machine with 2 torch threads, best of 3 runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def best_of(runs: int, work) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import numpy as np
    import torch
    from engine.bvae_data import encode_graphs
    from engine.bvae_eval import decode_latents
    from engine.citygraph import read_city_graph
    from engine.codec import decode_block
    from engine.train_bvae import encode_all, load_model
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default=str(ROOT / "out" / "cities" / "queens.gpkg"))
    parser.add_argument("--model", default=str(ROOT / "resources" / "models" / "bvae.pt"))
    parser.add_argument("--blocks", type=int, default=1000)
    args = parser.parse_args()
    torch.set_num_threads(2)
    graph = read_city_graph(args.city)
    loaded = load_model(args.model)
    rows = {}
    start = time.perf_counter()
    arrays = encode_graphs([graph], loaded.codec)
    rows["codec encode (blocks -> slots, masks)"] = (time.perf_counter() - start, len(arrays))
    index = np.resize(np.arange(len(arrays)), args.blocks)
    mu = None

    def encode():
        nonlocal mu
        mu, _ = encode_all(loaded.model, arrays, index, loaded.norm, loaded.codec)
    rows["BVAE encode (slots -> mu)"] = (best_of(3, encode), len(index))
    slots = None

    def decode():
        nonlocal slots
        slots = decode_latents(loaded, arrays, index, mu)
    rows["BVAE decode (mu -> slots)"] = (best_of(3, decode), len(index))
    from engine.codec import block_frame
    frames = [block_frame(graph.blocks[int(arrays.block[i])], loaded.codec) for i in index]

    def footprints():
        for frame, grid in zip(frames, slots):
            decode_block(frame, grid)
    rows["codec decode (slots -> footprints)"] = (best_of(3, footprints), len(index))
    print("| stage | seconds | blocks | ms / block |")
    print("|---|---|---|---|")
    for name, (seconds, n) in rows.items():
        print(f"| {name} | {seconds:.3f} | {n} | {1000 * seconds / n:.3f} |")
    both = rows["BVAE encode (slots -> mu)"][0] + rows["BVAE decode (mu -> slots)"][0]
    print(f"\nBVAE encode + decode of {len(index)} blocks: {both:.3f} s")
    with open(ROOT / "bench.json", "w", encoding="utf-8") as handle:
        json.dump({k: {"seconds": s, "blocks": n} for k, (s, n) in rows.items()}, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
