"""The commands that train and judge the models: ``train-bvae``, ``bvae-eval``, ``train-gmae`` and ``adapt``."""

from __future__ import annotations

import argparse
import os
import zipfile
import zlib


from ..common.errors import InputError
from ..common.files import check_destinations, write_json
from ..common.progress import TerminalBar, silent
from ..graph.graph_file import city_graph_names, read_city_graph
from .arguments import (add_model_arguments, command, finite_number, load_models, model_paths, print_table,
                        seed_number, whole_number)


@command("train-bvae", "train the block VAE and its DIM-Q codebook")
def add_train_bvae(p: argparse.ArgumentParser) -> None:
    from ..models.bvae import BVAEConfig
    from ..training.train_bvae import TrainConfig
    p.description = ("Encode the blocks of the city graph files, split them spatially (whole "
                     "1 km cells), train the block VAE, fit DIM-Q on the training mu and write "
                     "the model file.")
    p.add_argument("cities", nargs="+", metavar="CITY.gpkg", help="city graph files made by 'prepare'")
    p.add_argument("-o", "--output", required=True, metavar="MODEL.pt")
    p.add_argument("--epochs", type=whole_number(1), default=TrainConfig.epochs)
    p.add_argument("--batch", type=whole_number(1), default=TrainConfig.batch)
    p.add_argument("--lr", type=finite_number(0.0, 10.0, above=True), default=TrainConfig.lr)
    p.add_argument("--seed", type=seed_number, default=TrainConfig.seed)
    p.add_argument("--threads", type=whole_number(1, 256), default=TrainConfig.threads, help="torch threads (default %(default)s)")
    p.add_argument("--levels", type=whole_number(2, 4096), default=TrainConfig.levels, help="DIM-Q bins per dimension")
    p.add_argument("--layer", choices=("gat", "gcn", "sage"), default=BVAEConfig.layer)
    p.add_argument("--hidden", type=whole_number(1, 4096), default=BVAEConfig.hidden)
    p.add_argument("--heads", type=whole_number(1, 64), default=BVAEConfig.heads)
    p.add_argument("--depth", type=whole_number(1, 32), default=BVAEConfig.depth)
    p.add_argument("--latent", type=whole_number(1, 8192), default=BVAEConfig.latent)
    p.add_argument("--readout", choices=("slotwise", "pooled"), default=BVAEConfig.readout,
                   help="slot-wise: each slot reads and writes its own part of the latent; pooled: mean and max "
                        "pooling, one vector for every slot (default %(default)s)")
    p.add_argument("--dropout", type=finite_number(0.0, 0.99), default=BVAEConfig.dropout,
                   help="dropout on the slot codes of the slot-wise readout (default %(default)s)")
    p.add_argument("--exists-weight", type=finite_number(0.0), default=BVAEConfig.w_exists,
                   help="weight of the existence loss against the other losses (default %(default)s)")
    p.add_argument("--weight-decay", type=finite_number(0.0), default=TrainConfig.weight_decay,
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
    from ..models.bvae import BVAEConfig
    from ..models.bvae_data import BlockArrays, encode_graphs
    from ..training.train_bvae import TrainConfig, train_bvae
    check_destinations([("-o", args.output), ("--checkpoint", args.checkpoint or args.output + ".ckpt"),
                        ("--log", args.log), ("--dataset", args.dataset)], args.cities)
    from ..training.distributed import start, stop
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
    print_table(f"{args.output}: block VAE trained on {', '.join(meta['cities'])}",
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
    p.add_argument("--seed", type=seed_number, default=0, help="split and sigma sampling seed (as in training)")
    p.add_argument("--refine-steps", type=whole_number(0, 10000), default=None,
                   help="also the rows of mu refined by this many steps through the decoder (default: the "
                        "engine's setting; 0: none)")
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(run=run_bvae_eval)


def run_bvae_eval(args) -> int:
    from ..models.bvae_data import TEST, VAL, BlockArrays
    from ..evaluation.bvae_eval import ALL, evaluate_bvae
    from ..evaluation.metrics import METRIC_KEYS
    from ..models.bvae_model import REFINE_STEPS, load_model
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
    from ..training.train_gmae import GMAETrainConfig
    p.description = ("Encode every block with the BVAE into DIM-Q codes q_i and train the GMAE "
                     "to reconstruct masked codes of 500 m communities of the training cells.")
    p.add_argument("cities", nargs="+", metavar="CITY.gpkg")
    p.add_argument("--bvae", required=True, metavar="BVAE.pt")
    p.add_argument("-o", "--output", required=True, metavar="GMAE.pt")
    p.add_argument("--steps", type=whole_number(1), default=GMAETrainConfig.steps)
    p.add_argument("--batch", type=whole_number(1), default=GMAETrainConfig.batch, help="communities per step")
    p.add_argument("--radius", type=finite_number(0.0, above=True), default=GMAETrainConfig.radius_m, help="community radius, m")
    p.add_argument("--lr", type=finite_number(0.0, 10.0, above=True), default=GMAETrainConfig.lr)
    p.add_argument("--weight-decay", type=finite_number(0.0), default=GMAETrainConfig.weight_decay)
    p.add_argument("--isolate", type=finite_number(0.0, 1.0), default=GMAETrainConfig.isolate,
                   help="share of training blocks whose edges are dropped in each batch")
    p.add_argument("--eval-every", type=whole_number(1), default=GMAETrainConfig.eval_every, help="steps between evaluations")
    p.add_argument("--seed", type=seed_number, default=GMAETrainConfig.seed)
    p.add_argument("--split-seed", type=seed_number, metavar="SEED",
                   help="seed of the spatial split (default: --seed); keep it to vary only the training run")
    p.add_argument("--threads", type=whole_number(1, 256), default=GMAETrainConfig.threads)
    p.add_argument("--log", metavar="LOG.jsonl")
    p.add_argument("--checkpoint", metavar="CKPT", help="checkpoint file (default: OUTPUT.ckpt)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint if there is one")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=run_train_gmae)


def run_train_gmae(args) -> int:
    from ..models.bvae_model import load_model
    from ..training.train_gmae import GMAETrainConfig, train_gmae
    from ..models.gmae_model import city_codes
    from ..training.distributed import shard, start, stop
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
    print_table(f"{args.output}: GMAE trained on {', '.join(meta['cities'])}",
                 {"steps": train.steps, "seconds": meta["seconds"], "best_val_ce": meta["best_val_ce"]})
    return 0


@command("adapt", "fine-tune the GMAE on a city's own known blocks before completing it")
def add_adapt(p: argparse.ArgumentParser) -> None:
    from ..generation.adapt import AdaptConfig
    p.description = ("Fine-tune the GMAE on the known blocks of CITY (masked codes of its own communities, a share "
                     "of its cells held aside to stop early) and add them to its code bank; write one GMAE file "
                     "that 'generate CITY --model OUT.pt' uses with the same block VAE (docs/adapt.md).")
    p.add_argument("city", metavar="CITY.gpkg")
    p.add_argument("-o", "--output", required=True, metavar="OUT.pt")
    add_model_arguments(p)
    p.add_argument("--steps", type=whole_number(1, 100000), default=AdaptConfig.steps, help="training steps at most")
    p.add_argument("--seconds", type=finite_number(0.0), default=AdaptConfig.seconds,
                   help="stop the training after this many seconds (0: no cap; a cap makes the result depend "
                        "on the machine's speed)")
    p.add_argument("--seed", type=seed_number, default=AdaptConfig.seed)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_adapt)


def run_adapt(args) -> int:
    from ..generation.adapt import AdaptConfig, adapt_gmae
    from ..models.gmae_model import save_gmae
    check_destinations([("-o", args.output)], [args.city] + model_paths(args))
    bvae, gmae = load_models(args)
    graph = read_city_graph(args.city)
    model, record = adapt_gmae(graph, bvae, gmae, AdaptConfig(steps=args.steps, seconds=args.seconds, seed=args.seed),
                               progress=silent if args.quiet else TerminalBar())
    save_gmae(args.output, model, model.meta, model.bank, model.bvae_sha256)
    print_table(f"{args.output}: the GMAE adapted to {graph.name}",
                 {"known_blocks": record["known_blocks"], "held_aside": f"{record['aside_blocks']} ({record['aside_by']})",
                  "steps": record["steps"], "best_step": record["best_step"], "seconds": record["seconds"],
                  "held_aside_ce_before": record["aside_ce_before"], "held_aside_ce_after": record["aside_ce_after"]})
    return 0
