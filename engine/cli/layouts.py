"""The commands on layouts: ``generate`` (completion, generation, redesign), ``evaluate``, ``probe``, ``plot``."""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ..common.errors import InputError
from ..common.files import atomic_path, check_destinations, write_json
from ..common.progress import TerminalBar
from ..common.runtime import available_cores
from ..generation.options import GenerationOptions, MAX_VARIANTS, TYPICAL_HEIGHT_RANGE
from ..graph.graph_file import read_city_graph
from .arguments import (add_model_arguments, block_ids, command, file_of, finite_number, load_models,
                        model_paths, print_line, print_table, seed_number, whole_number)


#: ``generate``'s default number of processes for decoding and tidying (each holds a copy-on-write view of
#: the city and its own decoded blocks)
MAX_WORKERS = 4


@command("generate", "complete or generate a city's building layout")
def add_generate(p: argparse.ArgumentParser) -> None:
    from ..generation.options import (CANDIDATES, CODE_SOURCES, COPY_CANDIDATES, METHODS, SCHEDULES,
                                      STYLE_STRENGTH)
    Defaults = GenerationOptions
    p.description = ("Keep the priors (blocks with buildings, or a share of them) and generate "
                     "every other block by priority-scheduled GMAE generation; write buildings "
                     "with heights.")
    p.add_argument("city", metavar="CITY.gpkg")
    p.add_argument("-o", "--output", required=True, metavar="OUT.gpkg")
    add_model_arguments(p)
    p.add_argument("--method", choices=METHODS, default=Defaults.method)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--keep-existing", action="store_true", help="completion: blocks with buildings are priors")
    group.add_argument("--prior-fraction", type=finite_number(0.0, 1.0), help="keep this share of the blocks with buildings")
    group.add_argument("--regenerate-area", metavar="AREA",
                       help="redesign: generate every block whose centroid lies inside these polygons (any OGR "
                            "source and CRS; PATH|layername=NAME), keep every other building as it is")
    group.add_argument("--regenerate-blocks", type=block_ids, metavar="IDS",
                       help="redesign: generate these block ids (comma-separated), keep every other building")
    p.add_argument("--fill-empty", action="store_true",
                   help="redesign: also generate the blocks of the area known to be empty (a park or rail land "
                        "being redeveloped); by default they stay empty")
    p.add_argument("--variants", type=whole_number(1, MAX_VARIANTS), default=Defaults.variants,
                   help="write this many layouts, from seeds SEED .. SEED + K - 1, as layers buildings, "
                        "buildings_2, ... (and blocks, blocks_2, ...) of one file")
    p.add_argument("--steps", type=whole_number(1, 1000), default=Defaults.steps)
    p.add_argument("--schedule", choices=SCHEDULES, default=Defaults.schedule)
    p.add_argument("--choice-noise", type=finite_number(0.0), default=Defaults.choice_noise,
                   help="Gumbel noise on the confidence ranking, annealed to 0 (default %(default)s; 0: greedy)")
    p.add_argument("--codes-from", choices=CODE_SOURCES,
                   help="gmae: give each block the most likely real code of the known blocks most similar in shape "
                        "(pool, the default), or draw each dimension's bin from the prediction (bins, as COHO; the "
                        "default with --style-from)")
    p.add_argument("--candidates", type=whole_number(1, 1000),
                   help=f"how many known blocks of the most similar shape: the code pool chooses the most likely "
                        f"(default {CANDIDATES}); copy takes one at random (default {COPY_CANDIDATES}: the nearest)")
    p.add_argument("--seed", type=seed_number, default=Defaults.seed)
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
    heights = p.add_mutually_exclusive_group()
    heights.add_argument("--model-heights", action="store_true",
                         help="keep the block VAE's heights for generated buildings; by default, where the kept "
                              "buildings have at least 30 real heights (tagged or levels), each generated height is "
                              "set from the known heights around it (height_src: calibrated)")
    low, high = TYPICAL_HEIGHT_RANGE
    heights.add_argument("--typical-height", type=finite_number(low, high), metavar="M",
                         help=f"scale the generated buildings' heights so that their median is this typical height "
                              f"(m, {low:g} to {high:g}; about 3 m a storey), whatever the city knows, in place of "
                              "the setting from the known heights (height_src: typical height): for a district "
                              "whose heights the models cannot know")
    p.add_argument("--png", metavar="OUT.png", help="also draw the layout (the blocks nearest the centre)")
    p.add_argument("--timings", metavar="OUT.json", help="write the seconds of each stage (make bench reads it)")
    p.add_argument("--workers", type=whole_number(1, 64), default=None,
                   help="processes that decode and tidy the generated blocks (default: the available cores, at "
                        f"most {MAX_WORKERS}; the output is the same for any number)")
    p.add_argument("--style-from", metavar="OTHER.gpkg", help="steer generation towards this city's blocks")
    p.add_argument("--style-blocks", type=block_ids, metavar="IDS", help="comma-separated block ids of the style city to use")
    p.add_argument("--style-strength", type=whole_number(1, 64), default=STYLE_STRENGTH,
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
        calibrate_heights=not args.model_heights, typical_height=args.typical_height,
        fill_kept_heights=not args.no_height_fill,
        variants=args.variants, workers=workers)


def run_generate(args) -> int:
    from ..generation.height_calibration import CALIBRATED, TYPICAL
    from ..generation.layout_file import write_layouts
    from ..generation.layout_run import run_layouts
    check_destinations([("-o", args.output), ("--png", args.png), ("--timings", args.timings)],
                       [args.city, args.style_from, file_of(args.regenerate_area)] + model_paths(args))
    if args.style_blocks and not args.style_from:
        raise InputError("--style-blocks needs --style-from")
    redesign = args.regenerate_area is not None or args.regenerate_blocks is not None
    if args.fill_empty and not redesign:
        raise InputError("--fill-empty belongs to a redesign: give --regenerate-area or --regenerate-blocks")
    options = generation_options(args)
    clock = time.perf_counter()
    bvae, gmae = load_models(args, gmae_needed=options.method != "random")
    timings = {"load models": time.perf_counter() - clock}
    clock = time.perf_counter()
    graph = read_city_graph(args.city)
    timings["read city graph"] = time.perf_counter() - clock
    regenerate = None
    if args.regenerate_area is not None:
        from ..generation.area import blocks_in_area
        regenerate = blocks_in_area(graph, args.regenerate_area)
    elif args.regenerate_blocks is not None:
        from ..generation.area import blocks_of_ids
        regenerate = blocks_of_ids(graph, args.regenerate_blocks)
    start = time.monotonic()
    style = None
    if args.style_from:
        from ..generation.style import StyleSource
        from ..models.gmae_model import city_codes
        other = read_city_graph(args.style_from)
        style = StyleSource.from_codes(city_codes(other, bvae, options.seed), args.style_blocks,
                                       other.n_buildings_per_block > 0)
    run = run_layouts(graph, bvae, gmae, options, style=style, regenerate=regenerate, timings=timings,
                      progress=None if args.quiet else TerminalBar(), log=print_line)
    layout = run.layouts[0]
    clock = time.perf_counter()
    write_layouts(args.output, graph, run.layouts)
    timings["write GeoPackage"] = time.perf_counter() - clock
    if args.timings:
        write_json(args.timings, {"blocks": graph.n_blocks, "buildings": len(layout.footprints), "stages": timings})
    if args.png:
        from ..evaluation.plots import plot_layout
        with atomic_path(args.png) as temporary:
            plot_layout(graph, layout.footprints, layout.height, layout.source, temporary,
                        f"{graph.name}: {options.method} layout, {options.steps} steps")
    sources = np.array(layout.source, dtype=str)
    last = options.seed + options.variants - 1
    variants = f" ({options.variants} variants, seeds {options.seed} to {last}; the first:)" \
        if options.variants > 1 else ""
    print_table(f"{args.output}: {options.method} layout of {graph.name}{variants}",
                 {"blocks_generated": len(layout.generated_blocks), "buildings_prior": int((sources == "prior").sum()),
                  "buildings_in_no_block_kept": int((sources == "unassigned").sum()),
                  "kept_heights_predicted": run.filled or 0,
                  "buildings_generated": int((sources == "generated").sum()),
                  "generated_heights_calibrated": sum(h == CALIBRATED for h in layout.height_source),
                  "generated_heights_typical": sum(h == TYPICAL for h in layout.height_source),
                  "seconds": time.monotonic() - start})
    return 0


@command("evaluate", "score a generated layout against the real city (paper Tab. 1)")
def add_evaluate(p: argparse.ArgumentParser) -> None:
    p.description = ("CTS, CT, WD-5D, WD-CO, Overlap and Out-Blk of the generated blocks that "
                     "are known in the real city (docs/metrics.md).")
    p.add_argument("--real", required=True, metavar="CITY.gpkg", help="the city graph file")
    p.add_argument("--generated", required=True, metavar="OUT.gpkg", help="the output of 'generate'")
    p.add_argument("--variant", type=whole_number(1, MAX_VARIANTS),
                   help="which variant of a file of several (generate --variants)")
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(run=run_evaluate)


def run_evaluate(args) -> int:
    from ..evaluation.evaluate import evaluate_layout, read_layout_file
    check_destinations([("--json", args.json)], [args.real, args.generated])
    graph = read_city_graph(args.real)
    # refused unless a layout of --real
    buildings, generated = read_layout_file(args.generated, city=graph, variant=args.variant)
    result = evaluate_layout(graph, buildings, generated)
    print_table(f"{args.generated} against {args.real}", result)
    if args.json:
        write_json(args.json, result)
    return 0


@command("probe", "socio-economic probe of the GMAE features (supplement Sec. 5)")
def add_probe(p: argparse.ArgumentParser) -> None:
    from ..evaluation.probe import CLASSIFIERS
    p.description = ("Label blocks from polygons (e.g. census tracts) by quantiles of a field and "
                     "score a classifier on the GMAE features, the shape features and building "
                     "statistics under cross-validation grouped by label polygon.")
    p.add_argument("city", metavar="CITY.gpkg")
    p.add_argument("--labels", required=True, metavar="POLYGONS", help="label polygons (any OGR source)")
    p.add_argument("--field", required=True, help="numeric field of the label polygons")
    p.add_argument("--low", type=finite_number(0.0, 1.0, above=True), default=1 / 3, help="quantile below which a block is one class (1/3)")
    p.add_argument("--high", type=finite_number(0.0, 1.0), default=2 / 3, help="quantile above which it is the other (2/3)")
    p.add_argument("--higher-is-disadvantaged", action="store_true",
                   help="high values are the disadvantaged class (e.g. poverty); default: low values (income)")
    p.add_argument("--classifier", choices=CLASSIFIERS, default="svm")
    add_model_arguments(p)
    p.add_argument("--seed", type=seed_number, default=0)
    p.add_argument("-o", "--output", required=True, metavar="PROBE.gpkg")
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(run=run_probe)


def run_probe(args) -> int:
    from ..evaluation.probe import label_blocks, probe_city, read_labels, write_probe
    check_destinations([("-o", args.output), ("--json", args.json)],
                       [args.city, file_of(args.labels)] + model_paths(args))
    if args.low >= args.high:
        raise InputError(f"--low {args.low:g} must be below --high {args.high:g}")
    bvae, gmae = load_models(args)
    graph = read_city_graph(args.city)
    polygons, values = read_labels(args.labels, args.field, graph.crs)
    labels = label_blocks(graph, polygons, values, args.low, args.high, args.higher_is_disadvantaged)
    result = probe_city(graph, labels, bvae, gmae, args.classifier, args.seed)
    write_probe(args.output, graph, labels, result)
    for name, scores in result["scores"].items():
        print_table(f"{name} ({args.classifier}, grouped by label polygon)", scores)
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
    p.add_argument("--blocks", type=whole_number(1), default=60, help="how many central blocks to draw (60)")
    p.add_argument("--variant", type=whole_number(1, MAX_VARIANTS), help="which variant of layout files of several")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png")
    p.set_defaults(run=run_plot)


def run_plot(args) -> int:
    from ..evaluation.evaluate import read_layout_file
    from ..evaluation.plots import Panel, plot_panels, real_panel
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
