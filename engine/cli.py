"""The ``python3 -m engine`` command line: one sub-command a job, each with ``--help``."""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import time
import zipfile
import zlib

import numpy as np
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from .adjacency import AdjacencyOptions
from .assign import KNOWN_POLICIES, KnownOptions
from .blocks import MAX_SNAP_M, BlockOptions
from .citygraph import PrepareOptions, city_graph_names, prepare, read_city_graph, write_city_graph
from .codec import LIMITS as CODEC_LIMITS, CodecConfig
from .crs import label as crs_label
from .errors import InputError
from .files import (Interrupted, atomic_path, check_destinations, clear_interrupt, end_run, interruptible,
                    outputs_complete, pending_interrupt, raise_if_interrupted, remove_live_temporaries, same_file,
                    start_run, write_json)
from .forked import WorkerError
from .options import MAX_VARIANTS, GenerationOptions
from .progress import TerminalBar, silent
from .resources import shipped_model
from .runtime import available_cores
from .sources import DEFAULT_ROAD_CLASSES, ReadOptions, split_uri

#: ``generate``'s default number of processes for decoding and tidying (each holds a copy-on-write view of
#: the city and its own decoded blocks)
MAX_WORKERS = 4


#: sub-command name -> (its one-line summary, the function that adds its options to its parser)
COMMANDS: Dict[str, Tuple[str, Callable[[argparse.ArgumentParser], None]]] = {}


def command(name: str, summary: str) -> Callable:
    """Register the decorated function as the one that fills sub-command ``name``'s parser."""
    def register(add: Callable[[argparse.ArgumentParser], None]) -> Callable[[argparse.ArgumentParser], None]:
        COMMANDS[name] = (summary, add)
        return add
    return register


class CommandParser(argparse.ArgumentParser):
    """argparse's parser, but a bad option ends with the engine's one line ``error: ...`` and exit 2."""

    def error(self, message: str):
        sys.stderr.write(f"error: {self.prog}: {message} (see --help)\n")
        sys.exit(2)


def _bbox(text: str):
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if (len(values) != 4 or not all(np.isfinite(values)) or not (values[0] < values[2] and values[1] < values[3])
            or min(values[0], values[2]) < -180 or max(values[0], values[2]) > 180
            or min(values[1], values[3]) < -90 or max(values[1], values[3]) > 90):
        raise argparse.ArgumentTypeError("--bbox takes MIN_LON,MIN_LAT,MAX_LON,MAX_LAT in degrees, west < east, "
                                         "south < north")
    return values


def _number(low: Optional[float] = None, high: Optional[float] = None, above: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number at least ``low`` (more than it with ``above``) and at most ``high``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if (not np.isfinite(value) or (low is not None and (value <= low if above else value < low))
                or (high is not None and value > high)):
            bounds = [f"{'above' if above else 'at least'} {low:g}"] if low is not None else []
            bounds += [f"at most {high:g}"] if high is not None else []
            raise argparse.ArgumentTypeError(f"expected a finite number {' and '.join(bounds)}, got {text!r}")
        return value
    return parse


def _count(low: int = 1, high: Optional[int] = None) -> Callable[[str], int]:
    """An argparse type: a whole number at least ``low`` (and at most ``high``)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < low or (high is not None and value > high):
            span = f"from {low} to {high}" if high is not None else f"at least {low}"
            raise argparse.ArgumentTypeError(f"expected a whole number {span}, got {text}")
        return value
    return parse


#: random seeds: what numpy's and torch's generators both take
MAX_SEED = 2 ** 32 - 1
_seed = _count(0, MAX_SEED)
_positive = _number(0.0)


def _ids(text: str) -> List[int]:
    try:
        ids = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated block ids, got {text!r}") from None
    if not ids:
        raise argparse.ArgumentTypeError("expected at least one block id")
    wrong = [i for i in ids if not 0 <= i < 2 ** 63]
    if wrong:
        raise argparse.ArgumentTypeError(f"block ids are whole numbers from 0, got {wrong[0]}")
    return ids


def _path_of(uri: Optional[str]) -> Optional[str]:
    """The file of an OGR source (``PATH|layername=...``), or None."""
    return split_uri(uri)[0] if uri else None


def _print_table(title: str, rows: Dict[str, object]) -> None:
    print(title)
    width = max(len(k) for k in rows)
    for key, value in rows.items():
        text = f"{value:.3f}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {text}")


@command("prepare", "build a city graph GeoPackage from roads and buildings")
def add_prepare(p: argparse.ArgumentParser) -> None:
    p.description = ("Polygonise roads into city blocks, assign buildings, compute the block "
                     "features s_i and the block adjacency, and write the city graph file.")
    p.add_argument("sources", nargs="*", metavar="SRC",
                   help="OGR sources (OSM .pbf/.osm[.gz|.bz2], GeoJSON, FlatGeobuf, GeoPackage, Shapefile); "
                        "PATH|layername=NAME picks one layer. Lines are roads, polygons buildings.")
    p.add_argument("-o", "--output", required=True, metavar="CITY.gpkg", help="city graph file to write")
    p.add_argument("--name", help="city name (default: the first source's file name)")
    p.add_argument("--blocks", metavar="BLOCKS_SRC", help="polygon layer of blocks to use instead of roads")
    p.add_argument("--bbox", type=_bbox, metavar="W,S,E,N", help="read only this lon/lat box")
    p.add_argument("--crs", metavar="EPSG:N", help="CRS of sources that declare none")
    p.add_argument("--road-classes", default=",".join(DEFAULT_ROAD_CLASSES),
                   help="comma-separated OSM highway classes that bound blocks (default: %(default)s)")
    p.add_argument("--keep-tunnels", action="store_true", help="let tunnels bound blocks (default: dropped)")
    p.add_argument("--min-area", type=_positive, default=BlockOptions.min_area_m2, help="m2 (default %(default)s)")
    p.add_argument("--max-area", type=_positive, default=BlockOptions.max_area_m2, help="m2 (default %(default)s)")
    p.add_argument("--sliver-width", type=_positive, default=BlockOptions.sliver_width_m,
                   help="m; thinner empty faces are road medians (default %(default)s)")
    p.add_argument("--sliver-aspect", type=_positive, default=BlockOptions.sliver_aspect,
                   help="longer-to-wider empty faces are road medians (default %(default)s)")
    p.add_argument("--no-close-boundary", action="store_true",
                   help="do not close the network along the data extent")
    p.add_argument("--stray-km", type=_number(0.0, 1000.0), default=ReadOptions.stray_km,
                   help="km; features away from the main data by more than about this are left out and reported "
                        "(docs/city-graph.md; 0: keep every feature; default %(default)s)")
    p.add_argument("--snap", type=_number(0.0, MAX_SNAP_M), default=BlockOptions.snap_m,
                   help="m; a road end this close to another road is joined to it (0: off; default %(default)s; "
                        "about 1-2 m for roads cut at vector-tile edges)")
    p.add_argument("--bridge", type=_positive, default=AdjacencyOptions.bridge_m,
                   help="m; blocks this close across a dropped median are adjacent (default %(default)s)")
    p.add_argument("--empty-blocks", choices=KNOWN_POLICIES, default="auto",
                   help="whether empty blocks are known to be empty (default: decided from land use and "
                        "mapped neighbours)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_prepare)


def run_prepare(args) -> int:
    if not args.sources and not args.blocks:
        raise InputError("give at least one SRC (roads and buildings) or --blocks")
    check_destinations([("-o", args.output)], [_path_of(u) for u in list(args.sources) + [args.blocks]])
    named = [_path_of(u) for u in args.sources]
    for k, path in enumerate(named):
        twice = [u for u, other in zip(args.sources[:k], named[:k]) if same_file(path, other)
                 and split_uri(u)[1] == split_uri(args.sources[k])[1]]
        if twice:
            raise InputError(f"{args.sources[k]} is given twice (also as {twice[0]}): its features would count double")
    classes = tuple(c.strip() for c in args.road_classes.split(",") if c.strip())
    if not classes and not args.blocks:
        raise InputError("--road-classes names no class")
    if args.min_area >= args.max_area:
        raise InputError(f"--min-area {args.min_area:g} must be below --max-area {args.max_area:g}")
    options = PrepareOptions(
        read=ReadOptions(road_classes=classes, bbox_lonlat=args.bbox, assume_crs=args.crs,
                         drop_tunnels=not args.keep_tunnels, stray_km=args.stray_km),
        blocks=BlockOptions(min_area_m2=args.min_area, max_area_m2=args.max_area, sliver_width_m=args.sliver_width,
                            sliver_aspect=args.sliver_aspect, close_boundary=not args.no_close_boundary,
                            snap_m=args.snap),
        adjacency=AdjacencyOptions(bridge_m=args.bridge),
        known=KnownOptions(policy=args.empty_blocks))
    start = time.monotonic()
    progress = silent if args.quiet else TerminalBar()
    graph = prepare(args.sources, name=args.name, blocks=args.blocks, options=options, progress=progress)
    progress(0.9, "writing")
    write_city_graph(graph, args.output)
    progress(1.0, "done")
    summary = graph.summary()
    summary["seconds"] = time.monotonic() - start
    summary["ms_per_block"] = 1000.0 * summary["seconds"] / max(graph.n_blocks, 1)
    _print_table(f"{args.output}: city graph of {graph.name} in {crs_label(graph.crs)}", summary)
    return 0


@command("codec-eval", "round-trip every occupied block through the block codec")
def add_codec_eval(p: argparse.ArgumentParser) -> None:
    p.description = ("Encode every occupied block's buildings into the slot grid, decode them "
                     "back and print the reconstruction metrics (docs/metrics.md).")
    p.add_argument("city", metavar="CITY.gpkg", help="city graph file made by 'prepare'")
    p.add_argument("--json", metavar="OUT.json", help="also write the metrics as JSON")
    p.add_argument("--rows", type=_count(*CODEC_LIMITS["rows"]), default=CodecConfig.rows,
                   help="grid rows (default %(default)s)")
    p.add_argument("--cols", type=_count(*CODEC_LIMITS["cols"]), default=CodecConfig.cols,
                   help="grid columns (default %(default)s)")
    p.add_argument("--decoded", metavar="OUT.gpkg", help="also write the decoded and real buildings")
    p.add_argument("--png", metavar="OUT.png", help="also draw real against decoded buildings")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_codec_eval)


def run_codec_eval(args) -> int:
    from .codec_eval import evaluate_codec, write_decoded
    check_destinations([("--json", args.json), ("--decoded", args.decoded), ("--png", args.png)], [args.city])
    graph = read_city_graph(args.city)
    decoded: list = []
    result = evaluate_codec(graph, CodecConfig(rows=args.rows, cols=args.cols),
                            progress=silent if args.quiet else TerminalBar(), decoded=decoded)
    _print_table(f"codec round trip of {graph.name}", result)
    if args.json:
        write_json(args.json, result)
    if args.decoded:
        write_decoded(args.decoded, graph, decoded)
    if args.png:
        from .plots import plot_round_trip
        with atomic_path(args.png) as temporary:
            plot_round_trip(graph, decoded, temporary)
    return 0


@command("train-bvae", "train the block VAE and its DIM-Q codebook")
def add_train_bvae(p: argparse.ArgumentParser) -> None:
    from .bvae import BVAEConfig
    from .train_bvae import TrainConfig
    p.description = ("Encode the blocks of the city graph files, split them spatially (whole "
                     "1 km cells), train the block VAE, fit DIM-Q on the training mu and write "
                     "the model file.")
    p.add_argument("cities", nargs="+", metavar="CITY.gpkg", help="city graph files made by 'prepare'")
    p.add_argument("-o", "--output", required=True, metavar="MODEL.pt")
    p.add_argument("--epochs", type=_count(1), default=TrainConfig.epochs)
    p.add_argument("--batch", type=_count(1), default=TrainConfig.batch)
    p.add_argument("--lr", type=_number(0.0, 10.0, above=True), default=TrainConfig.lr)
    p.add_argument("--seed", type=_seed, default=TrainConfig.seed)
    p.add_argument("--threads", type=_count(1, 256), default=TrainConfig.threads, help="torch threads (default %(default)s)")
    p.add_argument("--levels", type=_count(2, 4096), default=TrainConfig.levels, help="DIM-Q bins per dimension")
    p.add_argument("--layer", choices=("gat", "gcn", "sage"), default=BVAEConfig.layer)
    p.add_argument("--hidden", type=_count(1, 4096), default=BVAEConfig.hidden)
    p.add_argument("--heads", type=_count(1, 64), default=BVAEConfig.heads)
    p.add_argument("--depth", type=_count(1, 32), default=BVAEConfig.depth)
    p.add_argument("--latent", type=_count(1, 8192), default=BVAEConfig.latent)
    p.add_argument("--readout", choices=("slotwise", "pooled"), default=BVAEConfig.readout,
                   help="slot-wise: each slot reads and writes its own part of the latent; pooled: mean and max "
                        "pooling, one vector for every slot (default %(default)s)")
    p.add_argument("--dropout", type=_number(0.0, 0.99), default=BVAEConfig.dropout,
                   help="dropout on the slot codes of the slot-wise readout (default %(default)s)")
    p.add_argument("--exists-weight", type=_number(0.0), default=BVAEConfig.w_exists,
                   help="weight of the existence loss against the other losses (default %(default)s)")
    p.add_argument("--weight-decay", type=_number(0.0), default=TrainConfig.weight_decay,
                   help="AdamW weight decay (default %(default)s)")
    p.add_argument("--no-augment", action="store_true", help="no flips in the canonical frame")
    p.add_argument("--row-counts", action="store_true", help="predict each row's building count (packed columns)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument("--checkpoint", metavar="CKPT", help="checkpoint file (default MODEL.pt.ckpt)")
    p.add_argument("--log", metavar="LOG.jsonl", help="append one JSON line of losses per epoch")
    p.add_argument("--dataset", metavar="BLOCKS.npz", help="cache of the encoded blocks (made if missing)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_train_bvae)


def run_train_bvae(args) -> int:
    from .bvae import BVAEConfig
    from .bvae_data import BlockArrays, encode_graphs
    from .train_bvae import TrainConfig, train_bvae
    check_destinations([("-o", args.output), ("--checkpoint", args.checkpoint or args.output + ".ckpt"),
                        ("--log", args.log), ("--dataset", args.dataset)], args.cities)
    from .distributed import start, stop
    ranks = start()                               # torchrun: this process's rank; else one process
    if ranks.distributed and not args.dataset:
        raise InputError("under torchrun give --dataset FILE.npz: rank 0 encodes the blocks into it, the others read it")
    progress = silent if args.quiet or not ranks.main else TerminalBar()
    if ranks.distributed and not ranks.main:
        import torch.distributed as dist
        dist.barrier()                            # wait for rank 0's dataset file
    arrays = None
    if args.dataset and os.path.exists(args.dataset):
        try:
            arrays = BlockArrays.load(args.dataset)
        except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error):  # older or broken: encode again
            arrays = None
    if arrays is not None and list(arrays.cities) != city_graph_names(args.cities):
        raise InputError(f"--dataset {args.dataset} holds the blocks of {', '.join(map(str, arrays.cities))}, not of "
                         f"the cities given ({', '.join(city_graph_names(args.cities))}); name another --dataset")
    if arrays is None:
        arrays = encode_graphs([read_city_graph(c) for c in args.cities], seed=args.seed, progress=progress)
        if args.dataset:
            arrays.save(args.dataset)
    if ranks.distributed and ranks.main:
        import torch.distributed as dist
        dist.barrier()
    config = BVAEConfig(layer=args.layer, hidden=args.hidden, heads=args.heads, depth=args.depth, latent=args.latent,
                        readout=args.readout, row_counts=args.row_counts, dropout=args.dropout,
                        w_exists=args.exists_weight)
    train = TrainConfig(epochs=args.epochs, batch=args.batch, lr=args.lr, weight_decay=args.weight_decay,
                        seed=args.seed, threads=args.threads,
                        augment=not args.no_augment, levels=args.levels)
    log = open(args.log, "a", encoding="utf-8") if args.log and ranks.main else None
    try:
        meta = train_bvae(arrays, args.output, config, train, resume=args.resume, progress=progress, log=log,
                          checkpoint=args.checkpoint, ranks=ranks)
    finally:
        if log:
            log.close()
        stop(ranks)
    if not ranks.main:
        return 0
    last = meta["history"][-1]
    _print_table(f"{args.output}: block VAE trained on {', '.join(meta['cities'])}",
                 {"train_blocks": meta["train_blocks"], "val_blocks": meta["val_blocks"],
                  "epochs": last["epoch"], "seconds": last["seconds"], "best_val_total": meta["best_val_total"]})
    return 0


@command("bvae-eval", "reconstruction table (paper Tab. 2) of a block VAE")
def add_bvae_eval(p: argparse.ArgumentParser) -> None:
    p.description = ("Encode and decode the held-out blocks with the BVAE, DIM-Q at L = 5, 10, "
                     "20, 30 and k-means, and print the six reconstruction metrics of each.")
    p.add_argument("cities", nargs="+", metavar="CITY.gpkg")
    p.add_argument("--model", required=True, metavar="MODEL.pt")
    p.add_argument("--split", choices=("test", "val", "all"), default="test",
                   help="blocks to score: the test or validation cells, or all: every well-mapped block (for a "
                        "city never trained on)")
    p.add_argument("--train-blocks", metavar="BLOCKS.npz",
                   help="the training blocks (train-bvae --dataset) the DIM-Q rows at other L, k-means and VQ learn "
                        "from (default: the training cells of the cities given)")
    p.add_argument("--seed", type=_seed, default=0, help="split and sigma sampling seed (as in training)")
    p.add_argument("--refine-steps", type=_count(0, 10000), default=None,
                   help="also the rows of mu refined by this many steps through the decoder (default: the "
                        "engine's setting; 0: none)")
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(run=run_bvae_eval)


def run_bvae_eval(args) -> int:
    from .bvae_data import TEST, VAL, BlockArrays
    from .bvae_eval import ALL, evaluate_bvae
    from .metrics import METRIC_KEYS
    from .bvae_model import REFINE_STEPS, load_model
    check_destinations([("--json", args.json)], list(args.cities) + [args.model] + [args.train_blocks or ""])
    loaded = load_model(args.model)
    graphs = [read_city_graph(c) for c in args.cities]
    train_arrays = None
    if args.train_blocks:
        try:
            train_arrays = BlockArrays.load(args.train_blocks)
        except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as error:
            raise InputError(f"--train-blocks {args.train_blocks}: not a block cache of train-bvae --dataset "
                             f"({error})") from None
    results = evaluate_bvae(loaded, graphs, train_arrays=train_arrays, seed=args.seed,
                            split={"test": TEST, "val": VAL, "all": ALL}[args.split],
                            refine_steps=REFINE_STEPS if args.refine_steps is None else args.refine_steps)
    print("| row | " + " | ".join(METRIC_KEYS) + " | blocks | cells |")
    print("|---" * (len(METRIC_KEYS) + 3) + "|")
    for name, row in results.items():
        print(f"| {name} | " + " | ".join(f"{row[k]:.2f}" for k in METRIC_KEYS)
              + f" | {row['n_test_blocks']} | {row['n_cells']} |")
    resamples = next(iter(results.values()))["bootstrap_resamples"]
    print(f"\nadded to the codec's round trip, [95 % interval, paired bootstrap of {resamples} resamples of the cells]")
    print("| row | " + " | ".join(METRIC_KEYS) + " |")
    print("|---" * (len(METRIC_KEYS) + 1) + "|")
    for name, row in results.items():
        if name != "codec":
            print(f"| {name} | " + " | ".join("{:.2f} [{:.2f}, {:.2f}]".format(*row["added"][k]) for k in METRIC_KEYS)
                  + " |")
    if args.json:
        write_json(args.json, results)
    return 0


@command("train-gmae", "train the city-scale graph masked autoencoder")
def add_train_gmae(p: argparse.ArgumentParser) -> None:
    from .train_gmae import GMAETrainConfig
    p.description = ("Encode every block with the BVAE into DIM-Q codes q_i and train the GMAE "
                     "to reconstruct masked codes of 500 m communities of the training cells.")
    p.add_argument("cities", nargs="+", metavar="CITY.gpkg")
    p.add_argument("--bvae", required=True, metavar="BVAE.pt")
    p.add_argument("-o", "--output", required=True, metavar="GMAE.pt")
    p.add_argument("--steps", type=_count(1), default=GMAETrainConfig.steps)
    p.add_argument("--batch", type=_count(1), default=GMAETrainConfig.batch, help="communities per step")
    p.add_argument("--radius", type=_number(0.0, above=True), default=GMAETrainConfig.radius_m, help="community radius, m")
    p.add_argument("--lr", type=_number(0.0, 10.0, above=True), default=GMAETrainConfig.lr)
    p.add_argument("--weight-decay", type=_number(0.0), default=GMAETrainConfig.weight_decay)
    p.add_argument("--isolate", type=_number(0.0, 1.0), default=GMAETrainConfig.isolate,
                   help="share of training blocks whose edges are dropped in each batch")
    p.add_argument("--eval-every", type=_count(1), default=GMAETrainConfig.eval_every, help="steps between evaluations")
    p.add_argument("--seed", type=_seed, default=GMAETrainConfig.seed)
    p.add_argument("--split-seed", type=_seed, metavar="SEED",
                   help="seed of the spatial split (default: --seed); keep it to vary only the training run")
    p.add_argument("--threads", type=_count(1, 256), default=GMAETrainConfig.threads)
    p.add_argument("--log", metavar="LOG.jsonl")
    p.add_argument("--checkpoint", metavar="CKPT", help="checkpoint file (default: OUTPUT.ckpt)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint if there is one")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=run_train_gmae)


def run_train_gmae(args) -> int:
    from .bvae_model import load_model
    from .train_gmae import GMAETrainConfig, train_gmae
    from .gmae_model import city_codes
    from .distributed import shard, start, stop
    check_destinations([("-o", args.output), ("--checkpoint", args.checkpoint or args.output + ".ckpt"),
                        ("--log", args.log)], list(args.cities) + [args.bvae])
    ranks = start()                               # torchrun: this process's rank; else one process
    bvae = load_model(args.bvae)
    mine = shard(args.cities, ranks)
    if not mine:
        raise InputError(f"{ranks.world} processes for {len(args.cities)} cities: give every rank a city")
    split_seed = args.seed if args.split_seed is None else args.split_seed
    cities = [city_codes(read_city_graph(c), bvae, split_seed) for c in mine]
    names = [os.path.splitext(os.path.basename(c))[0] for c in args.cities] if ranks.distributed else None
    train = GMAETrainConfig(steps=args.steps, batch=args.batch, radius_m=args.radius, lr=args.lr,
                            weight_decay=args.weight_decay, seed=args.seed, threads=args.threads,
                            eval_every=args.eval_every, isolate=args.isolate)
    log = open(args.log, "a", encoding="utf-8") if args.log and ranks.main else None
    try:
        meta = train_gmae(cities, bvae, args.output, train=train,
                          progress=silent if args.quiet or not ranks.main else TerminalBar(),
                          log=log, checkpoint=args.checkpoint, resume=args.resume, ranks=ranks, names=names)
    finally:
        if log:
            log.close()
        stop(ranks)
    if not ranks.main:
        return 0
    _print_table(f"{args.output}: GMAE trained on {', '.join(meta['cities'])}",
                 {"steps": train.steps, "seconds": meta["seconds"], "best_val_ce": meta["best_val_ce"]})
    return 0


def _add_model_arguments(p) -> None:
    p.add_argument("--model", metavar="GMAE.pt", help="GMAE model (default: the shipped one)")
    p.add_argument("--bvae", metavar="BVAE.pt", help="block VAE model (default: the shipped one)")


def _model_paths(args) -> List[str]:
    """The block VAE and GMAE files ``--bvae`` / ``--model`` name, or the shipped ones."""
    return [args.bvae or shipped_model("bvae.pt"), args.model or shipped_model("gmae.pt")]


def _load_models(args, gmae_needed: bool = True):
    """The (block VAE, GMAE) of ``--bvae`` / ``--model``, the shipped ones by default; GMAE None if not needed."""
    from .bvae_model import load_model
    from .gmae_model import load_gmae
    bvae_path = args.bvae or shipped_model("bvae.pt")
    bvae = load_model(bvae_path)
    if not gmae_needed:
        return bvae, None
    # a GMAE only with the block VAE whose codes it was trained on (gmae_model.check_pair)
    return bvae, load_gmae(args.model or shipped_model("gmae.pt"), bvae=bvae, bvae_path=bvae_path)


@command("adapt", "fine-tune the GMAE on a city's own known blocks before completing it")
def add_adapt(p: argparse.ArgumentParser) -> None:
    from .adapt import AdaptConfig
    p.description = ("Fine-tune the GMAE on the known blocks of CITY (masked codes of its own communities, a share "
                     "of its cells held aside to stop early) and add them to its code bank; write one GMAE file "
                     "that 'generate CITY --model OUT.pt' uses with the same block VAE (docs/adapt.md).")
    p.add_argument("city", metavar="CITY.gpkg")
    p.add_argument("-o", "--output", required=True, metavar="OUT.pt")
    _add_model_arguments(p)
    p.add_argument("--steps", type=_count(1, 100000), default=AdaptConfig.steps, help="training steps at most")
    p.add_argument("--seconds", type=_number(0.0), default=AdaptConfig.seconds,
                   help="stop the training after this many seconds (0: no cap; a cap makes the result depend "
                        "on the machine's speed)")
    p.add_argument("--seed", type=_seed, default=AdaptConfig.seed)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_adapt)


def run_adapt(args) -> int:
    from .adapt import AdaptConfig, adapt_gmae
    from .gmae_model import save_gmae
    check_destinations([("-o", args.output)], [args.city] + _model_paths(args))
    bvae, gmae = _load_models(args)
    graph = read_city_graph(args.city)
    model, record = adapt_gmae(graph, bvae, gmae, AdaptConfig(steps=args.steps, seconds=args.seconds, seed=args.seed),
                               progress=silent if args.quiet else TerminalBar())
    save_gmae(args.output, model, model.meta, model.bank, model.bvae_sha256)
    _print_table(f"{args.output}: the GMAE adapted to {graph.name}",
                 {"known_blocks": record["known_blocks"], "held_aside": f"{record['aside_blocks']} ({record['aside_by']})",
                  "steps": record["steps"], "best_step": record["best_step"], "seconds": record["seconds"],
                  "held_aside_ce_before": record["aside_ce_before"], "held_aside_ce_after": record["aside_ce_after"]})
    return 0


@command("generate", "complete or generate a city's building layout")
def add_generate(p: argparse.ArgumentParser) -> None:
    from .options import CANDIDATES, CODE_SOURCES, COPY_CANDIDATES, METHODS, SCHEDULES, STYLE_STRENGTH
    Defaults = GenerationOptions
    p.description = ("Keep the priors (blocks with buildings, or a share of them) and generate "
                     "every other block by priority-scheduled GMAE generation; write buildings "
                     "with heights.")
    p.add_argument("city", metavar="CITY.gpkg")
    p.add_argument("-o", "--output", required=True, metavar="OUT.gpkg")
    _add_model_arguments(p)
    p.add_argument("--method", choices=METHODS, default=Defaults.method)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--keep-existing", action="store_true", help="completion: blocks with buildings are priors")
    group.add_argument("--prior-fraction", type=_number(0.0, 1.0), help="keep this share of the blocks with buildings")
    group.add_argument("--regenerate-area", metavar="AREA",
                       help="redesign: generate every block whose centroid lies inside these polygons (any OGR "
                            "source and CRS; PATH|layername=NAME), keep every other building as it is")
    group.add_argument("--regenerate-blocks", type=_ids, metavar="IDS",
                       help="redesign: generate these block ids (comma-separated), keep every other building")
    p.add_argument("--fill-empty", action="store_true",
                   help="redesign: also generate the blocks of the area known to be empty (a park or rail land "
                        "being redeveloped); by default they stay empty")
    p.add_argument("--variants", type=_count(1, MAX_VARIANTS), default=Defaults.variants,
                   help="write this many layouts, from seeds SEED .. SEED + K - 1, as layers buildings, "
                        "buildings_2, ... (and blocks, blocks_2, ...) of one file")
    p.add_argument("--steps", type=_count(1, 1000), default=Defaults.steps)
    p.add_argument("--schedule", choices=SCHEDULES, default=Defaults.schedule)
    p.add_argument("--choice-noise", type=_number(0.0), default=Defaults.choice_noise,
                   help="Gumbel noise on the confidence ranking, annealed to 0 (default %(default)s; 0: greedy)")
    p.add_argument("--codes-from", choices=CODE_SOURCES,
                   help="gmae: give each block the most likely real code of the known blocks most similar in shape "
                        "(pool, the default), or draw each dimension's bin from the prediction (bins, as COHO; the "
                        "default with --style-from)")
    p.add_argument("--candidates", type=_count(1, 1000),
                   help=f"how many known blocks of the most similar shape: the code pool chooses the most likely "
                        f"(default {CANDIDATES}); copy takes one at random (default {COPY_CANDIDATES}: the nearest)")
    p.add_argument("--seed", type=_seed, default=Defaults.seed)
    p.add_argument("--raw", action="store_true",
                   help="write the decoder's footprints as they are (default: moved inside or cut to the block, "
                        "overlaps removed)")
    p.add_argument("--fill-open-space", action="store_true",
                   help="also generate buildings in blocks the data marks as open space (parks, water, cemeteries, "
                        "pitches: known_reason landuse); by default they stay empty")
    p.add_argument("--no-height-fill", action="store_true",
                   help="leave kept buildings without a height (and without levels) NULL; by default their height "
                        "is predicted from their footprint and the city's known heights (height_src: predicted; in a city "
                        "without any, the block VAE's reading: block VAE)")
    p.add_argument("--adapt", action="store_true",
                   help="fine-tune the GMAE on this city's known blocks first (as the adapt command does, in "
                        "memory; skipped where the city has fewer than 30 known blocks)")
    p.add_argument("--model-heights", action="store_true",
                   help="keep the block VAE's heights for generated buildings; by default, where the kept buildings "
                        "have at least 30 real heights (tagged or levels), each generated height is set from the "
                        "known heights around it (height_src: calibrated)")
    p.add_argument("--png", metavar="OUT.png", help="also draw the layout (the blocks nearest the centre)")
    p.add_argument("--timings", metavar="OUT.json", help="write the seconds of each stage (make bench reads it)")
    p.add_argument("--workers", type=_count(1, 64), default=None,
                   help="processes that decode and tidy the generated blocks (default: the available cores, at "
                        f"most {MAX_WORKERS}; the output is the same for any number)")
    p.add_argument("--style-from", metavar="OTHER.gpkg", help="steer generation towards this city's blocks")
    p.add_argument("--style-blocks", type=_ids, metavar="IDS", help="comma-separated block ids of the style city to use")
    p.add_argument("--style-strength", type=_count(1, 64), default=STYLE_STRENGTH,
                   help="super nodes per generated block (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_generate)


def generation_options(args) -> GenerationOptions:
    """The run's options from the ``generate`` arguments: the command line's one binding of them."""
    style_strength = args.style_strength if args.style_from else 0
    workers = min(MAX_WORKERS, available_cores()) if args.workers is None else args.workers
    # without --prior-fraction this is completion (--keep-existing, the default)
    return GenerationOptions(
        keep_existing=args.prior_fraction is None, prior_fraction=args.prior_fraction,
        fill_open_space=args.fill_open_space, fill_empty=args.fill_empty, method=args.method, steps=args.steps,
        schedule=args.schedule, seed=args.seed, codes_from=args.codes_from, candidates=args.candidates,
        choice_noise=args.choice_noise, style_strength=style_strength, adapt=args.adapt, tidy=not args.raw,
        calibrate_heights=not args.model_heights, fill_kept_heights=not args.no_height_fill,
        variants=args.variants, workers=workers)


def run_generate(args) -> int:
    from .layout_file import write_layouts
    from .layout_run import run_layouts
    check_destinations([("-o", args.output), ("--png", args.png), ("--timings", args.timings)],
                       [args.city, args.style_from, _path_of(args.regenerate_area)] + _model_paths(args))
    if args.style_blocks and not args.style_from:
        raise InputError("--style-blocks needs --style-from")
    redesign = args.regenerate_area is not None or args.regenerate_blocks is not None
    if args.fill_empty and not redesign:
        raise InputError("--fill-empty belongs to a redesign: give --regenerate-area or --regenerate-blocks")
    options = generation_options(args)
    clock = time.perf_counter()
    bvae, gmae = _load_models(args, gmae_needed=options.method != "random")
    timings = {"load models": time.perf_counter() - clock}
    clock = time.perf_counter()
    graph = read_city_graph(args.city)
    timings["read city graph"] = time.perf_counter() - clock
    regenerate = None
    if args.regenerate_area is not None:
        from .area import blocks_in_area
        regenerate = blocks_in_area(graph, args.regenerate_area)
    elif args.regenerate_blocks is not None:
        from .area import blocks_of_ids
        regenerate = blocks_of_ids(graph, args.regenerate_blocks)
    start = time.monotonic()
    style = None
    if args.style_from:
        from .style import StyleSource
        from .gmae_model import city_codes
        other = read_city_graph(args.style_from)
        style = StyleSource.from_codes(city_codes(other, bvae, options.seed), args.style_blocks,
                                       other.n_buildings_per_block > 0)
    run = run_layouts(graph, bvae, gmae, options, style=style, regenerate=regenerate, timings=timings,
                      progress=None if args.quiet else TerminalBar(), log=_print_line)
    layout = run.layouts[0]
    clock = time.perf_counter()
    write_layouts(args.output, graph, run.layouts)
    timings["write GeoPackage"] = time.perf_counter() - clock
    if args.timings:
        write_json(args.timings, {"blocks": graph.n_blocks, "buildings": len(layout.footprints), "stages": timings})
    if args.png:
        from .plots import plot_layout
        with atomic_path(args.png) as temporary:
            plot_layout(graph, layout.footprints, layout.height, layout.source, temporary,
                        f"{graph.name}: {options.method} layout, {options.steps} steps")
    sources = np.array(layout.source, dtype=str)
    last = options.seed + options.variants - 1
    variants = f" ({options.variants} variants, seeds {options.seed} to {last}; the first:)" \
        if options.variants > 1 else ""
    _print_table(f"{args.output}: {options.method} layout of {graph.name}{variants}",
                 {"blocks_generated": len(layout.generated_blocks), "buildings_prior": int((sources == "prior").sum()),
                  "buildings_in_no_block_kept": int((sources == "unassigned").sum()),
                  "kept_heights_predicted": run.filled or 0,
                  "buildings_generated": int((sources == "generated").sum()),
                  "generated_heights_calibrated": sum(h == "calibrated" for h in layout.height_source),
                  "seconds": time.monotonic() - start})
    return 0


def _print_line(line: str) -> None:
    TerminalBar.end_open_lines()
    print(line, flush=True)


@command("evaluate", "score a generated layout against the real city (paper Tab. 1)")
def add_evaluate(p: argparse.ArgumentParser) -> None:
    p.description = ("CTS, CT, WD-5D, WD-CO, Overlap and Out-Blk of the generated blocks that "
                     "are known in the real city (docs/metrics.md).")
    p.add_argument("--real", required=True, metavar="CITY.gpkg", help="the city graph file")
    p.add_argument("--generated", required=True, metavar="OUT.gpkg", help="the output of 'generate'")
    p.add_argument("--variant", type=_count(1, MAX_VARIANTS),
                   help="which variant of a file of several (generate --variants)")
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(run=run_evaluate)


def run_evaluate(args) -> int:
    from .evaluate import evaluate_layout, read_layout_file
    check_destinations([("--json", args.json)], [args.real, args.generated])
    graph = read_city_graph(args.real)
    # refused unless a layout of --real
    buildings, generated = read_layout_file(args.generated, city=graph, variant=args.variant)
    result = evaluate_layout(graph, buildings, generated)
    _print_table(f"{args.generated} against {args.real}", result)
    if args.json:
        write_json(args.json, result)
    return 0


@command("probe", "socio-economic probe of the GMAE features (supplement Sec. 5)")
def add_probe(p: argparse.ArgumentParser) -> None:
    from .probe import CLASSIFIERS
    p.description = ("Label blocks from polygons (e.g. census tracts) by quantiles of a field and "
                     "score a classifier on the GMAE features, the shape features and building "
                     "statistics under cross-validation grouped by label polygon.")
    p.add_argument("city", metavar="CITY.gpkg")
    p.add_argument("--labels", required=True, metavar="POLYGONS", help="label polygons (any OGR source)")
    p.add_argument("--field", required=True, help="numeric field of the label polygons")
    p.add_argument("--low", type=_number(0.0, 1.0, above=True), default=1 / 3, help="quantile below which a block is one class (1/3)")
    p.add_argument("--high", type=_number(0.0, 1.0), default=2 / 3, help="quantile above which it is the other (2/3)")
    p.add_argument("--higher-is-disadvantaged", action="store_true",
                   help="high values are the disadvantaged class (e.g. poverty); default: low values (income)")
    p.add_argument("--classifier", choices=CLASSIFIERS, default="svm")
    _add_model_arguments(p)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("-o", "--output", required=True, metavar="PROBE.gpkg")
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(run=run_probe)


def run_probe(args) -> int:
    from .probe import label_blocks, probe_city, read_labels, write_probe
    check_destinations([("-o", args.output), ("--json", args.json)],
                       [args.city, _path_of(args.labels)] + _model_paths(args))
    if args.low >= args.high:
        raise InputError(f"--low {args.low:g} must be below --high {args.high:g}")
    bvae, gmae = _load_models(args)
    graph = read_city_graph(args.city)
    polygons, values = read_labels(args.labels, args.field, graph.crs)
    labels = label_blocks(graph, polygons, values, args.low, args.high, args.higher_is_disadvantaged)
    result = probe_city(graph, labels, bvae, gmae, args.classifier, args.seed)
    write_probe(args.output, graph, labels, result)
    for name, scores in result["scores"].items():
        _print_table(f"{name} ({args.classifier}, grouped by label polygon)", scores)
    if args.json:
        write_json(args.json, result["scores"])
    return 0


@command("plot", "draw the real city and layouts side by side (PNG)")
def add_plot(p: argparse.ArgumentParser) -> None:
    p.description = ("The central blocks of the real city and of each layout written by "
                     "'generate', one height colour scale, and a histogram of buildings per "
                     "block.")
    p.add_argument("city", metavar="CITY.gpkg")
    p.add_argument("layouts", nargs="+", metavar="LAYOUT.gpkg")
    p.add_argument("--titles", help="comma-separated panel titles for the layouts (default: file names)")
    p.add_argument("--blocks", type=_count(1), default=60, help="how many central blocks to draw (60)")
    p.add_argument("--variant", type=_count(1, MAX_VARIANTS), help="which variant of layout files of several")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png")
    p.set_defaults(run=run_plot)


def run_plot(args) -> int:
    from .evaluate import read_layout_file
    from .plots import Panel, plot_panels, real_panel
    check_destinations([("-o", args.output)], [args.city] + list(args.layouts))
    graph = read_city_graph(args.city)
    titles = args.titles.split(",") if args.titles else [os.path.basename(p) for p in args.layouts]
    if len(titles) != len(args.layouts):
        raise InputError(f"--titles names {len(titles)} panels for {len(args.layouts)} layouts")
    panels = [real_panel(graph)]
    for title, path in zip(titles, args.layouts):
        buildings, _ = read_layout_file(path, city=graph, variant=args.variant)
        panels.append(Panel(title, [b[0] for b in buildings], [b[2] for b in buildings], [b[3] for b in buildings]))
    with atomic_path(args.output) as temporary:
        plot_panels(graph, panels, temporary, graph.name, args.blocks, counts=True)
    print(args.output)
    return 0


#: commands that run the models without training them: torch set to ``runtime.INFERENCE_THREADS``
INFERENCE_COMMANDS = ("bvae-eval", "generate", "probe", "adapt")


def parser(wanted: Optional[str] = None) -> argparse.ArgumentParser:
    """The command line's parser: every sub-command's options (``wanted`` None), or only those of command
    ``wanted`` and the others' names and summaries ("" or an unknown name: no command's options). The model
    commands' option defaults come from modules that import torch (0.8 s and 185 MB here), which
    ``prepare``, ``codec-eval``, ``evaluate`` and ``plot`` do not need."""
    top = CommandParser(prog="python3 -m engine", description="COHO city layout engine")
    commands = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (summary, add) in COMMANDS.items():
        sub = commands.add_parser(name, help=summary)
        if wanted is None or name == wanted:
            add(sub)
    return top


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run one command: 0 when it succeeded; 2 and one line ``error: ...`` on stderr for bad input or an
    output that cannot be written; 130 / 143 when interrupted by SIGINT / SIGTERM (nothing half-written is
    left); 1 for a failure of the engine itself (its traceback only with COHO_DEBUG=1)."""
    start_run()
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        with interruptible():
            args = parser(next((a for a in argv if not a.startswith("-")), "")).parse_args(argv)
            if args.command in INFERENCE_COMMANDS:
                from .runtime import use_threads
                use_threads()
            status = args.run(args)
            end_run()                             # the result is in: a signal from now on is only kept
            if not outputs_complete():
                raise_if_interrupted()            # a signal whose Interrupted was swallowed (in a finaliser)
            return status
    except (Exception, KeyboardInterrupt) as err:
        end_run()
        return _status_of(err)
    finally:
        end_run()
        clear_interrupt()


def _interrupt_behind(err: BaseException) -> Optional[int]:
    """The signal that ended the run: ``err`` itself, an interrupt it was raised while handling (a second
    exception while an output was being removed) or one whose ``Interrupted`` was swallowed; None if none."""
    seen: set = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return err.signum if isinstance(err, Interrupted) else signal.SIGINT
        seen.add(id(err))
        err = err.__context__
    return pending_interrupt()


def _status_of(err: BaseException) -> int:
    """The exit status of a run that ended with ``err``, after its one ``error:`` line (none when a signal
    came once every output was complete: the run's work is done)."""
    signum = _interrupt_behind(err)
    if signum is not None:
        return 0 if isinstance(err, KeyboardInterrupt) and outputs_complete() else _interrupted(signum)
    if isinstance(err, InputError):
        return _fail(str(err), 2)
    if isinstance(err, WorkerError):
        return _fail(str(err), 1)
    if isinstance(err, MemoryError):
        return _fail("out of memory (try fewer --workers or a smaller area)", 1)
    if isinstance(err, BrokenPipeError):      # the summary's reader left (``| head``): the work is done
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    if isinstance(err, OSError):
        where = f"{err.filename}: " if err.filename else ""
        return _fail(f"{where}{err.strerror or err}", 2)
    interrupted = INTERRUPTED_BY.match(str(err))  # torch turns a signal during its import into this
    if isinstance(err, RuntimeError) and interrupted:
        return _interrupted(int(interrupted.group(1)))
    if os.environ.get("COHO_DEBUG"):          # an engine failure: one line unless asked for the traceback
        raise err
    return _fail(f"unexpected {type(err).__name__}: {err} (COHO_DEBUG=1 shows where; please report it)", 1)


#: how torch reports a signal that came while it was busy
INTERRUPTED_BY = re.compile(r"Interrupted: signal (\d+)")


def _interrupted(signum: int) -> int:
    """The one line of an interrupted run; what was half-written is removed, the rest of the shutdown is
    quiet (objects that still hold a removed file may complain while they go)."""
    sys.unraisablehook = lambda unraisable: None
    return _fail(f"interrupted by {signal.Signals(signum).name}; every file not yet complete was removed",
                 128 + signum)


def _fail(message: str, status: int) -> int:
    """Remove what is half-written, print the one error line, return ``status``."""
    remove_live_temporaries()
    TerminalBar.end_open_lines()
    first = message.strip().splitlines()[0] if message.strip() else "failed"
    print(f"error: {first}", file=sys.stderr)
    return status
