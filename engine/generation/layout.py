"""Completion and generation of a city's layout, decoded to footprints (``layout_file`` writes it).

``complete_city`` picks the priors (``keep_existing``: every block with buildings; or a random
``prior_fraction`` of them), gives every other block a code by one of ``METHODS`` and decodes each
generated code with the BVAE into footprints with heights. Priors keep their real buildings; completion
(``keep_existing``) also passes through the buildings that stand in no block (source ``unassigned``).
A kept building keeps its input attributes: ``layout_file.write_layout`` writes them after
``schema.BUILDING_FIELDS`` (``building_fields``, ``building_rows``; ``kept_attributes`` gives them by the
input's own names).

* ``gmae``: priority-scheduled GMAE generation (COHO).
* ``random``: bins drawn from the per-dimension marginals (uniform, by construction of DIM-Q).
* ``copy``: the code of the most similar known block by s_i alone (standardised Euclidean distance over the
  GMAE's training blocks and this city's priors).
* ``independent``: each block on its own, from its shape alone (GlobalMapper-like): the GMAE's prediction for
  the block with every edge removed, so no neighbour informs it; one step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial
from typing import Dict, List, Optional

import numpy as np
from scipy.spatial import cKDTree

from ..common.errors import InputError
from ..common.forked import can_fork, forked_map
from ..common.polygon_store import PolygonStore
from ..common.progress import ProgressCallback, substep
from ..common.runtime import collector_paused
from ..footprints.codec import block_frame, decode_block_rings
from ..footprints.tidy import block_footprints
from ..graph.assign import open_space_blocks
from ..graph.citygraph import CityGraph
from ..models.bvae_data import BlockArrays, axis_frame_mask, frame_vector, trainable_blocks
from ..models.bvae_model import DECODE_BATCH, LoadedBVAE, decode_latents
from ..models.dimq import sigma_noise
from ..models.gmae_model import city_codes
from .decoded_heights import decoded_heights
from .generate import CodePool, scheduled_generation
from .height_calibration import calibrate_layout_heights, level_layout_heights
from .heights import HeightOptions, fit_predict, levels_of
from .options import GenerationOptions
from .schema import HEIGHT_SOURCES

#: generated blocks decoded at once: bounds the memory of their frames and slot grids in a large city (whole
#: decoding batches, so that splitting the work keeps every batch as it is)
DECODE_CHUNK = 32 * DECODE_BATCH
#: candidates beyond k that ``nearest_rows``' k-d tree proposes per row
NEAREST_SLACK = 4


@dataclass
class Layout:
    footprints: PolygonStore = field(default_factory=PolygonStore)   # shapely to readers, WKB to writers
    block: List[int] = field(default_factory=list)
    height: List[float] = field(default_factory=list)
    source: List[str] = field(default_factory=list)
    confidence: List[float] = field(default_factory=list)
    step: List[int] = field(default_factory=list)
    origin: List[int] = field(default_factory=list)          # a kept building's index in the city graph, or -1
    height_source: List[str] = field(default_factory=list)   # schema.HEIGHT_SOURCES' words, or "generated",
                                                             # "calibrated", "typical height"
    generated_blocks: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    block_step: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    block_confidence: np.ndarray = field(default_factory=lambda: np.zeros(0))


def choose_priors(graph: CityGraph, has_code: np.ndarray, keep_existing: bool, prior_fraction: Optional[float],
                  rng: np.random.Generator) -> np.ndarray:
    """Blocks whose real buildings are kept: all occupied ones (completion) or a share of the coded ones."""
    if keep_existing:
        return graph.n_buildings_per_block > 0
    occupied = (graph.n_buildings_per_block > 0) & has_code
    fraction = 0.0 if prior_fraction is None else prior_fraction       # from 0 to 1 (GenerationOptions)
    candidates = np.flatnonzero(occupied)
    prior = np.zeros(graph.n_blocks, dtype=bool)
    prior[rng.choice(candidates, size=int(round(fraction * len(candidates))), replace=False)] = True
    return prior


@collector_paused()
def complete_city(graph: CityGraph, bvae: LoadedBVAE, gmae=None, options: GenerationOptions = GenerationOptions(),
                  style=None, regenerate: Optional[np.ndarray] = None, decode: Optional[np.ndarray] = None,
                  timings: Optional[Dict[str, float]] = None,
                  progress: Optional[ProgressCallback] = None) -> Layout:
    """One layout of ``graph`` as ``options`` (``options.GenerationOptions``) ask; its ``seed`` alone (the
    variants and the kept buildings' heights are ``run_layouts``').

    Completion (``keep_existing``) keeps every block with buildings as a prior and every building in no block;
    ``prior_fraction`` keeps that share of them. The priors' codes are the GMAE's visible context; the other
    blocks get codes by ``method``: ``gmae`` (scheduled generation; ``pool`` codes: each accepted block the most
    likely code of its ``pool_candidates`` known blocks most similar in shape, the GMAE's training blocks and the
    priors; ``bins``: every dimension's bin drawn from the prediction, as COHO), ``copy`` (the code of one of its
    shape-nearest known blocks, drawn at random), ``independent`` (the GMAE without edges, one step) or
    ``random``. Blocks the data marks as open space (``open_space_blocks``: parks, water, ...) stay empty
    unless ``fill_open_space`` (the benchmarks fill them, as the paper's protocol generates every block).
    ``style`` (a ``style.StyleSource``) with ``style_strength`` > 0 steers the GMAE by super nodes.
    ``regenerate`` (bool per block): a redesign; these blocks are generated (their buildings left out), every
    other building is kept as in completion and no other block is generated; known-empty blocks among them
    stay empty unless ``fill_empty`` (``regenerated_blocks``). It needs ``keep_existing``.
    ``decode`` (bool per block): decode only these generated blocks to footprints (an evaluation of part of
    a city); every block is still generated, so the schedule and the codes do not change. ``tidy``: cut
    generated footprints to their block and remove overlaps (``tidy.tidy_block``). ``workers`` > 1: the
    generated blocks are decoded and tidied in up to that many processes (one per share of whole decoding
    batches; ``forked``): the same output as one process, in the same order. ``calibrate_heights``: the
    generated heights set from the kept buildings' real heights around them where there are enough
    (``height_calibration``); False: the block VAE's heights as decoded. ``typical_height``, if given, is the
    median of the generated buildings' heights instead (``height_calibration.level_layout_heights``). ``timings``, if given, receives the
    seconds of each stage (codes, generation, BVAE decoding, footprints).
    ``progress``, if given, is called between the pieces of the work (``PROGRESS_SHARES``: the priors'
    codes, each generation step and chunk of its predictions, each decoding batch and each decoded block,
    in one process); a callback that raises (``progress.Cancelled``) stops the work there. It draws
    nothing and splits no batch: the layout is the same with and without it.
    """
    method, seed, keep_existing = options.method, options.seed, options.keep_existing
    clock = Stopwatch(timings)
    if method != "random" and gmae is None:
        raise InputError(f"the {method} method needs a GMAE model (--model)")
    steered = style is not None and options.style_strength > 0
    codes_from = options.code_source(steered)
    if steered and codes_from == "pool":
        raise InputError("a style city steers the drawn bins: generate with it using the bins code source")
    candidates, workers = options.pool_candidates, options.workers
    rng = np.random.default_rng(seed)
    has_code = np.zeros(graph.n_blocks, dtype=bool)
    has_code[trainable_blocks(graph)] = True
    if regenerate is not None and not keep_existing:
        raise InputError("regenerating an area keeps every other building: it excludes a prior fraction")
    prior = choose_priors(graph, has_code, keep_existing, options.prior_fraction, rng)
    if regenerate is not None:
        prior &= ~regenerate
    report = StageProgress(progress)
    report("priors", 0.0, "codes of the priors")
    codes = city_codes(graph, bvae, seed, only=prior,       # only the priors' codes are ever read
                       progress=report.part("priors"), with_split=False)
    clock.lap("codes of the priors")
    report("generation", 0.0, f"{method} generation")
    generate = ~prior                        # priors without a code (at the extent's edge) are context only
    if regenerate is not None:
        generate = regenerated_blocks(graph, regenerate, options.fill_empty)
    elif not options.fill_open_space:
        generate &= ~open_space_blocks(graph)
    known = prior & codes.has_code
    block_step, block_confidence = np.where(prior, 0, 1), np.zeros(graph.n_blocks)
    if gmae is not None:                     # the known layouts that copy and the code pool take from
        pool_s, pool_q = np.concatenate([gmae.bank.s, codes.s[known]]), np.concatenate([gmae.bank.q, codes.q[known]])
    if method == "gmae":
        inputs = (codes.q, known, generate, codes.s, [tuple(e) for e in graph.edges], graph.centroids)
        if steered:
            from .style import with_super_nodes
            inputs = with_super_nodes(*inputs, style, options.style_strength, rng)
        pool = None
        if codes_from == "pool":
            choices = np.zeros((len(inputs[0]), min(candidates, len(pool_q))), dtype=np.int64)  # super nodes: unused
            choices[np.flatnonzero(generate)] = nearest_rows(codes.s[generate], pool_s, choices.shape[1])
            pool = CodePool(pool_q, choices)
        result = scheduled_generation(gmae, *inputs, options.steps, options.schedule, seed,
                                      temperature=options.temperature, choice_noise=options.choice_noise, pool=pool,
                                      progress=report.part("generation"))
        n = graph.n_blocks                       # super nodes (beyond n) are dropped here
        q, block_step, block_confidence = result.q[:n], result.step[:n], result.confidence[:n]
    elif method == "independent":
        result = scheduled_generation(gmae, codes.q, known, generate, codes.s, [], graph.centroids, 1,
                                      options.schedule, seed, progress=report.part("generation"))
        q, block_confidence = result.q, result.confidence
    elif method == "copy":
        q = codes.q.copy()
        q[generate] = pool_q[copy_rows(codes.s[generate], pool_s, candidates, rng)]
    else:
        q = codes.q.copy()
        q[generate] = rng.integers(0, bvae.dimq.levels, size=(int(generate.sum()), q.shape[1]))
    if method in ("copy", "random"):         # no model probability: confidence NULL
        block_confidence = np.where(generate, np.nan, 0.0)
    clock.lap(f"{method} generation")
    report("decoding", 0.0, "decoding")
    todo = np.flatnonzero(generate & (True if decode is None else decode))
    z = bvae.dimq.dequantise(np.clip(q[todo], 0, bvae.dimq.levels - 1))
    z = z + sigma_noise(bvae.sigma_bank, len(todo), rng)
    layout = Layout(generated_blocks=todo, block_step=block_step, block_confidence=block_confidence)
    for b in np.flatnonzero(prior):
        for i in graph.buildings_of(b):
            append_existing(layout, graph, i, int(b), "prior")
    if keep_existing:                        # completion keeps every building, also those in no block
        for i in np.flatnonzero(graph.building_block < 0):
            append_existing(layout, graph, i, -1, "unassigned")
    clock.lap("prior buildings")
    # whole decoding batches dealt in turn, so each block is decoded with the same neighbours in its batch
    # as in one process (the same bits), and the processes get a similar mix of blocks
    turn = (np.arange(len(todo)) // DECODE_BATCH) % workers
    parts = [(todo[turn == k], z[turn == k]) for k in range(workers) if k == 0 or (turn == k).any()]
    processes = len(parts) if can_fork() else 1
    decoded = forked_map(lambda part: decode_generated(graph, bvae, part[0], part[1], options.tidy,
                                                       timings if processes == 1 else None,
                                                       report.part("decoding") if processes == 1 else None), parts)
    if processes > 1:                        # (one process: its stages are timed inside decode_generated)
        clock.lap(f"block frames, BVAE decoding, {footprint_stage(options.tidy)} ({processes} processes)")
    report("decoding", 1.0, "decoded")
    clock = Stopwatch(timings)
    append_generated(layout, decoded, graph.n_blocks)
    clock.lap("collecting footprints")
    if options.typical_height is not None:
        level_layout_heights(layout.height, layout.height_source, layout.origin, options.typical_height)
        clock.lap("heights around the typical height")
    elif options.calibrate_heights:
        calibrate_layout_heights(layout.footprints, layout.height, layout.height_source, layout.origin)
        clock.lap("calibrating heights")
    return layout


def regenerated_blocks(graph: CityGraph, area: np.ndarray, fill_empty: bool = False) -> np.ndarray:
    """(bool per block) the blocks of ``area`` a redesign generates: all of them with ``fill_empty``, else
    those that are not known to be empty (open space, or an empty block among mapped ones)."""
    known_empty = graph.known & (graph.n_buildings_per_block == 0)
    return area & (fill_empty | ~known_empty)


def append_existing(layout: Layout, graph: CityGraph, i: int, block: int, source: str) -> None:
    """Append the city's building ``i`` as it is (block -1: in no block)."""
    layout.footprints.append_from(graph.buildings, i)
    layout.block.append(block)
    layout.height.append(float(graph.heights[i]))
    layout.source.append(source)
    layout.confidence.append(1.0)
    layout.step.append(0)
    layout.origin.append(int(i))
    layout.height_source.append(HEIGHT_SOURCES.get(graph.height_sources[i], "missing"))


def append_generated(layout: Layout, decoded: List[Dict[str, np.ndarray]], n_blocks: int) -> None:
    """Append the footprints of ``decode_generated``'s parts to ``layout`` in the order of its generated
    blocks, whichever part decoded them."""
    block, height = np.concatenate([d["block"] for d in decoded]), np.concatenate([d["height"] for d in decoded])
    wkb = []
    for d in decoded:
        data, ends = d["wkb"].tobytes(), d["wkb_end"].tolist()
        wkb.extend(data[start:end] for start, end in zip([0] + ends[:-1], ends))
    rank = np.zeros(n_blocks, dtype=np.int64)
    rank[layout.generated_blocks] = np.arange(len(layout.generated_blocks))
    for i in np.argsort(rank[block], kind="stable"):
        b = int(block[i])
        layout.footprints.append(wkb[i])
        layout.block.append(b)
        layout.height.append(float(height[i]))
        layout.source.append("generated")
        layout.confidence.append(float(np.exp(layout.block_confidence[b])))
        layout.step.append(int(layout.block_step[b]))
        layout.origin.append(-1)
        layout.height_source.append("generated")


def decode_generated(graph: CityGraph, bvae: LoadedBVAE, blocks: np.ndarray, z: np.ndarray, tidy: bool,
                     timings: Optional[Dict[str, float]] = None,
                     progress: Optional[ProgressCallback] = None) -> Dict[str, np.ndarray]:
    """The footprints of generated ``blocks`` decoded from their latents ``z``, as arrays (what a worker
    process sends back): ``block`` and ``height`` per footprint, ``wkb`` every footprint's WKB one after
    the other (uint8) and ``wkb_end`` where each ends. ``progress``, if given, is called after each
    decoding batch and each block's footprints; a chunk is then decoded one batch of ``DECODE_BATCH`` at a
    time, the same batches as at once, so the same bits."""
    clock = Stopwatch(timings)
    block: List[int] = []
    height: List[float] = []
    wkb: List[bytes] = []
    for start in range(0, len(blocks), DECODE_CHUNK):
        chunk = np.arange(start, min(start + DECODE_CHUNK, len(blocks)))
        piece = DECODE_BATCH if progress is not None else len(chunk)
        for first in range(0, len(chunk), piece):
            part = chunk[first:first + piece]
            frames, slots = decode_codes(graph, bvae, blocks[part], z[part])
            clock.lap("block frames and BVAE decoding")
            if progress is not None:
                progress(part[0] / len(blocks), "decoding blocks")
            for index, b, frame, grid in zip(part, blocks[part], frames, slots):
                rings = decode_block_rings(frame, grid, bvae.codec.cols)
                footprints, kept = block_footprints(graph, b, rings, tidy)
                wkb.extend(footprints.wkb(k) for k in range(len(kept)))
                height.extend(rings.heights[kept].tolist())
                block.extend([int(b)] * len(kept))
                if progress is not None:
                    progress((index + 1) / len(blocks), "decoding blocks")
            clock.lap(footprint_stage(tidy))
    ends = np.cumsum([len(w) for w in wkb], dtype=np.int64)
    return {"block": np.array(block, dtype=np.int64), "height": np.array(height, dtype=np.float64),
            "wkb": np.frombuffer(b"".join(wkb), dtype=np.uint8), "wkb_end": ends}


#: the share of ``complete_city``'s progress each stage takes: (start, end) in [0, 1]
PROGRESS_SHARES = {"priors": (0.0, 0.1), "generation": (0.1, 0.4), "decoding": (0.4, 1.0)}


class StageProgress:
    """``complete_city``'s progress by stage: ``report(stage, share, message)`` and ``report.part(stage)``,
    a callback of the stage's own [0, 1]; with no callback, nothing at all (``part`` gives None)."""

    def __init__(self, progress: Optional[ProgressCallback]) -> None:
        self.progress = progress

    def __call__(self, stage: str, share: float, message: str) -> None:
        if self.progress is not None:
            start, end = PROGRESS_SHARES[stage]
            self.progress(start + (end - start) * share, message)

    def part(self, stage: str) -> Optional[ProgressCallback]:
        return None if self.progress is None else substep(self.progress, *PROGRESS_SHARES[stage])


def footprint_stage(tidy: bool) -> str:
    return "footprints and tidying" if tidy else "footprints"


def decode_codes(graph: CityGraph, bvae: LoadedBVAE, blocks: np.ndarray, z: np.ndarray):
    """The block frames and the decoded slot grids (n, S, 9) of latents ``z`` for ``blocks``."""
    frames = [block_frame(graph.blocks[b], bvae.codec) for b in blocks]
    n = len(blocks)
    arrays = BlockArrays(np.zeros((n, bvae.codec.slots, 9), np.float32),
                         np.stack([axis_frame_mask(graph.blocks[b], f) for b, f in zip(blocks, frames)])
                         if n else np.zeros((0, 16, 16), np.float32),
                         np.stack([frame_vector(graph.blocks[b], f) for b, f in zip(blocks, frames)])
                         if n else np.zeros((0, 13), np.float32),
                         np.zeros(n, np.int8), np.zeros(n, np.int16), blocks.astype(np.int32),
                         np.full((n, bvae.codec.slots), -1, np.int32), [graph.name])
    return frames, decode_latents(bvae, arrays, np.arange(n), z, batch=DECODE_BATCH)


class Stopwatch:
    """Seconds between laps, added to a dict under each lap's name (nothing if the dict is None)."""

    def __init__(self, into: Optional[Dict[str, float]]) -> None:
        self.into, self.last = into, time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        if self.into is not None:
            self.into[name] = self.into.get(name, 0.0) + now - self.last
        self.last = now


def nearest_rows(s: np.ndarray, pool_s: np.ndarray, k: int) -> np.ndarray:
    """For each row of ``s``, the indices (n, k) of the ``k`` pool blocks with the nearest standardised shape
    inputs, nearest first (equal distances: the lower index first).

    A k-d tree proposes ``k + NEAREST_SLACK`` candidates per row; their float32 distances are those of a full
    comparison, and a row whose k-th distance comes within rounding of the farthest candidate (a tie at the
    edge) is compared with the whole pool instead, so the result is the full comparison's."""
    if len(pool_s) == 0:
        raise InputError("no known block to take a layout from (copy, or codes from the pool)")
    for name, values in (("blocks to generate", s), ("known blocks", pool_s)):
        if not np.isfinite(values).all():
            bad = int((~np.isfinite(values)).any(1).sum())
            raise InputError(f"{bad} {name} have shape features that are not finite numbers (NaN or "
                             "infinite): prepare the city graph again")
    scale = pool_s.std(0) + 1e-6
    pool, wanted = pool_s / scale, s / scale
    k, reach = min(k, len(pool)), min(len(pool), k + NEAREST_SLACK)
    tree = cKDTree(pool.astype(np.float64))
    nearest = np.empty((len(s), k), dtype=np.int64)
    for start in range(0, len(s), 1024):          # chunks keep the candidate arrays small
        part = wanted[start:start + 1024]
        farthest, found = tree.query(part.astype(np.float64), k=reach)
        found, farthest = found.reshape(len(part), reach), np.asarray(farthest).reshape(len(part), reach)[:, -1]
        distance = ((part[:, None, :] - pool[found]) ** 2).sum(-1)
        order = np.lexsort((found, distance), axis=1)[:, :k]
        nearest[start:start + len(part)] = np.take_along_axis(found, order, axis=1)
        kth = np.take_along_axis(distance, order[:, -1:], axis=1)[:, 0]
        unsure = np.flatnonzero(kth >= farthest ** 2 * (1.0 - 1e-5)) if reach < len(pool) else np.zeros(0, int)
        for row in unsure:                        # a tie at the candidates' edge: the whole pool decides
            d = ((part[row] - pool) ** 2).sum(-1)
            nearest[start + row] = np.lexsort((np.arange(len(pool)), d))[:k]
    return nearest


def copy_rows(s: np.ndarray, pool_s: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """For each row of ``s``, the pool row that ``copy`` takes: one of the ``k`` nearest shapes, drawn at
    random; with k = 1 the nearest, and ``rng`` is not drawn from."""
    options = nearest_rows(s, pool_s, k)
    if options.shape[1] == 1:
        return options[:, 0]
    return options[np.arange(len(options)), rng.integers(0, options.shape[1], len(options))]


@collector_paused()
def fill_kept_heights(graph: CityGraph, layout: Layout, options: HeightOptions = HeightOptions(),
                      bvae: Optional[LoadedBVAE] = None) -> int:
    """Give every kept building without a height one (``heights.fit_predict`` from the city's known
    heights; in a city without any, ``bvae``'s reading where it is given), its ``height_source`` saying
    how; the number filled."""
    rows = [k for k, i in enumerate(layout.origin) if i >= 0 and not np.isfinite(layout.height[k])]
    if not rows:
        return 0
    known = np.asarray(graph.heights, dtype=float)
    targets = np.array([layout.origin[k] for k in rows])
    fallback = None if bvae is None else partial(decoded_heights, graph, bvae)
    predicted, how = fit_predict(graph, known, levels_of(graph), targets, options, fallback=fallback)
    for k, value in zip(rows, predicted):
        layout.height[k] = float(value)
        layout.height_source[k] = how
    return len(rows)


