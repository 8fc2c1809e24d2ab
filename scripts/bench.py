"""Benchmarks as tables (writes bench.json): codec and block VAE throughput on real Queens blocks, then
``prepare`` and ``generate`` end to end, as whole processes, per city, with their stages and peak memory.

Usage: /usr/bin/python3 scripts/bench.py [--city out/cities/queens.gpkg] [--model resources/models/bvae.pt]
       [--cities queens wuhan aleppo] [--steps 1 12]
Throughput: wall-clock seconds with the engine's torch threads (``runtime.use_threads``), best of 3 runs.
End to end: one run each of ``/usr/bin/time python3 -m engine prepare`` (the shared raw file) and
``... generate --prior-fraction 0 --steps T --timings`` (every block generated from roads), wall time and peak RSS. The paper's figure
(supplement Sec. 6, 12 steps on an RTX A5000): COHO 7.94 ms per block, GlobalMapper 5.62, LayoutDM 20.24.
"""

from __future__ import annotations

import argparse
import json
import os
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
    from engine.models.bvae_data import encode_graphs
    from engine.models.bvae_model import decode_latents
    from engine.graph.graph_file import read_city_graph
    from engine.footprints.codec import decode_block
    from engine.common.runtime import use_threads
    from engine.models.bvae_model import encode_all, load_model
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default=str(ROOT / "out" / "cities" / "queens.gpkg"))
    parser.add_argument("--model", default=str(ROOT / "resources" / "models" / "bvae.pt"))
    parser.add_argument("--blocks", type=int, default=1000)
    parser.add_argument("--cities", nargs="*", default=["queens", "wuhan", "aleppo"],
                        help="cities (names of scripts/prepare_cities.py) to prepare and generate end to end")
    parser.add_argument("--steps", nargs="+", type=int, default=[1, 12])
    args = parser.parse_args()
    use_threads()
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
    from engine.footprints.codec import block_frame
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
    results = {"throughput": {k: {"seconds": s, "blocks": n} for k, (s, n) in rows.items()},
               "end_to_end": end_to_end(args.cities, args.steps)}
    with open(ROOT / "bench.json", "w", encoding="utf-8") as handle:
        json.dump(results, handle, indent=2)
    return 0


def tree_memory_mb(pid: int) -> float:
    """The proportional set size (PSS: shared pages split among their sharers) of process ``pid`` and all
    its descendants, in MB; 0 for processes that have ended."""
    total, todo = 0, [pid]
    while todo:
        process = todo.pop()
        try:
            with open(f"/proc/{process}/smaps_rollup") as rollup:
                total += next(int(line.split()[1]) for line in rollup if line.startswith("Pss:"))
            for task in os.listdir(f"/proc/{process}/task"):
                with open(f"/proc/{process}/task/{task}/children") as children:
                    todo.extend(int(child) for child in children.read().split())
        except (OSError, StopIteration):      # ended between two reads
            continue
    return total / 1024.0


def timed(command, every: float = 0.0) -> tuple:
    """(wall seconds, peak RSS in MB of its largest process by GNU time, peak PSS in MB of all its processes
    together, sampled every ``every`` seconds: 0 for no samples, which cost CPU time) of a whole process."""
    import subprocess
    import tempfile
    with tempfile.NamedTemporaryFile("r", suffix=".txt") as report, tempfile.TemporaryFile("w+") as errors:
        process = subprocess.Popen(["/usr/bin/time", "-f", "%e %M", "-o", report.name, *command], cwd=ROOT,
                                   stdout=subprocess.DEVNULL, stderr=errors, text=True)
        together = 0.0
        while every > 0 and process.poll() is None:
            together = max(together, tree_memory_mb(process.pid))
            time.sleep(every)
        process.wait()
        if every > 0 and together == 0.0:
            raise RuntimeError("could not read the memory of the process (/proc/PID/smaps_rollup)")
        if process.returncode != 0:
            errors.seek(0)
            raise RuntimeError(f"{' '.join(command)} failed: {errors.read()[-500:]}")
        wall, kilobytes = report.read().split()[-2:]
    return float(wall), float(kilobytes) / 1024.0, together


def end_to_end(cities, steps) -> dict:
    """``prepare`` and ``generate`` of each city as whole processes; prints a table per command."""
    import tempfile
    sys.path.insert(0, str(ROOT / "scripts"))
    from prepare_cities import CITIES
    raw = ROOT.parent / "shared" / "data" / "raw"
    out = {}
    print("\n| city | command | blocks | buildings written | seconds | ms / block | peak RSS MB | stages (s) |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for name in cities:
            source, extra = CITIES[name]
            graph_file = f"{folder}/{name}.gpkg"
            wall, rss, _ = timed([sys.executable, "-m", "engine", "prepare", str(raw / source), "--name", name, "-o",
                               graph_file, "--quiet", *extra])
            from osgeo import ogr
            written = ogr.Open(graph_file)
            blocks = written.GetLayerByName("blocks").GetFeatureCount()
            del written
            out[f"{name}/prepare"] = {"seconds": wall, "peak_rss_mb": rss, "blocks": blocks}
            print(f"| {name} | prepare | {blocks} | - | {wall:.2f} | {1000 * wall / blocks:.2f} | {rss:.0f} | - |",
                  flush=True)
            for t in steps:
                report = f"{folder}/{name}_{t}.json"
                wall, rss, _ = timed([sys.executable, "-m", "engine", "generate", graph_file, "-o",
                                   f"{folder}/{name}_{t}_out.gpkg", "--prior-fraction", "0", "--steps", str(t),
                                   "--timings", report])
                stages = json.load(open(report))
                out[f"{name}/generate_T{t}"] = {"seconds": wall, "peak_rss_mb": rss, **stages}
                detail = ", ".join(f"{k} {v:.2f}" for k, v in stages["stages"].items())
                print(f"| {name} | generate T = {t} | {stages['blocks']} | {stages['buildings']} | {wall:.2f} | "
                      f"{1000 * wall / stages['blocks']:.2f} | {rss:.0f} | {detail} |", flush=True)
    return out


if __name__ == "__main__":
    raise SystemExit(main())
