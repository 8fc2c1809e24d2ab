"""The commands on data: ``prepare`` (sources to a city graph) and ``codec-eval`` (the codec's round trip)."""

from __future__ import annotations

import argparse
import time


from ..common.errors import InputError
from ..common.files import atomic_path, check_destinations, same_file, write_json
from ..common.progress import TerminalBar, silent
from ..footprints.codec import CodecConfig, LIMITS as CODEC_LIMITS
from ..graph.adjacency import AdjacencyOptions
from ..graph.assign import KNOWN_POLICIES, KnownOptions
from ..graph.blocks import BlockOptions, MAX_SNAP_M
from ..graph.citygraph import PrepareOptions, prepare
from ..graph.graph_file import read_city_graph, write_city_graph
from ..reading.crs import label as crs_label
from ..reading.ogr_layers import split_uri
from ..reading.osm_tags import DEFAULT_ROAD_CLASSES
from ..reading.source_data import ReadOptions
from .arguments import bbox_degrees, command, file_of, finite_number, positive_number, print_table, whole_number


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
    p.add_argument("--bbox", type=bbox_degrees, metavar="W,S,E,N", help="read only this lon/lat box")
    p.add_argument("--crs", metavar="EPSG:N", help="CRS of sources that declare none")
    p.add_argument("--road-classes", default=",".join(DEFAULT_ROAD_CLASSES),
                   help="comma-separated OSM highway classes that bound blocks (default: %(default)s)")
    p.add_argument("--keep-tunnels", action="store_true", help="let tunnels bound blocks (default: dropped)")
    p.add_argument("--min-area", type=positive_number, default=BlockOptions.min_area_m2, help="m2 (default %(default)s)")
    p.add_argument("--max-area", type=positive_number, default=BlockOptions.max_area_m2, help="m2 (default %(default)s)")
    p.add_argument("--sliver-width", type=positive_number, default=BlockOptions.sliver_width_m,
                   help="m; thinner empty faces are road medians (default %(default)s)")
    p.add_argument("--sliver-aspect", type=positive_number, default=BlockOptions.sliver_aspect,
                   help="longer-to-wider empty faces are road medians (default %(default)s)")
    p.add_argument("--no-close-boundary", action="store_true",
                   help="do not close the network along the data extent")
    p.add_argument("--stray-km", type=finite_number(0.0, 1000.0), default=ReadOptions.stray_km,
                   help="km; features away from the main data by more than about this are left out and reported "
                        "(docs/city-graph.md; 0: keep every feature; default %(default)s)")
    p.add_argument("--snap", type=finite_number(0.0, MAX_SNAP_M), default=BlockOptions.snap_m,
                   help="m; a road end this close to another road is joined to it (0: off; default %(default)s; "
                        "about 1-2 m for roads cut at vector-tile edges)")
    p.add_argument("--bridge", type=positive_number, default=AdjacencyOptions.bridge_m,
                   help="m; blocks this close across a dropped median are adjacent (default %(default)s)")
    p.add_argument("--empty-blocks", choices=KNOWN_POLICIES, default="auto",
                   help="whether empty blocks are known to be empty (default: decided from land use and "
                        "mapped neighbours)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_prepare)


def run_prepare(args) -> int:
    if not args.sources and not args.blocks:
        raise InputError("give at least one SRC (roads and buildings) or --blocks")
    check_destinations([("-o", args.output)], [file_of(u) for u in list(args.sources) + [args.blocks]])
    named = [file_of(u) for u in args.sources]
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
    print_table(f"{args.output}: city graph of {graph.name} in {crs_label(graph.crs)}", summary)
    return 0


@command("codec-eval", "round-trip every occupied block through the block codec")
def add_codec_eval(p: argparse.ArgumentParser) -> None:
    p.description = ("Encode every occupied block's buildings into the slot grid, decode them "
                     "back and print the reconstruction metrics (docs/metrics.md).")
    p.add_argument("city", metavar="CITY.gpkg", help="city graph file made by 'prepare'")
    p.add_argument("--json", metavar="OUT.json", help="also write the metrics as JSON")
    p.add_argument("--rows", type=whole_number(*CODEC_LIMITS["rows"]), default=CodecConfig.rows,
                   help="grid rows (default %(default)s)")
    p.add_argument("--cols", type=whole_number(*CODEC_LIMITS["cols"]), default=CodecConfig.cols,
                   help="grid columns (default %(default)s)")
    p.add_argument("--decoded", metavar="OUT.gpkg", help="also write the decoded and real buildings")
    p.add_argument("--png", metavar="OUT.png", help="also draw real against decoded buildings")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_codec_eval)


def run_codec_eval(args) -> int:
    from ..evaluation.codec_eval import evaluate_codec, write_decoded
    check_destinations([("--json", args.json), ("--decoded", args.decoded), ("--png", args.png)], [args.city])
    graph = read_city_graph(args.city)
    decoded: list = []
    result = evaluate_codec(graph, CodecConfig(rows=args.rows, cols=args.cols),
                            progress=silent if args.quiet else TerminalBar(), decoded=decoded)
    print_table(f"codec round trip of {graph.name}", result)
    if args.json:
        write_json(args.json, result)
    if args.decoded:
        write_decoded(args.decoded, graph, decoded)
    if args.png:
        from ..evaluation.plots import plot_round_trip
        with atomic_path(args.png) as temporary:
            plot_round_trip(graph, decoded, temporary)
    return 0
