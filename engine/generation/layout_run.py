"""A whole generation or completion run, as the command line and the Processing tools start it.

``run_layouts`` takes one ``options.GenerationOptions`` and does what a run asks beyond one layout: adapting
the GMAE to the city first (``adapt``), the ``variants`` layouts (``layout.complete_city``, seeds ``seed`` ..
``seed + variants - 1``), and the kept buildings' missing heights (``fill_kept_heights``, predicted once
and given to every variant: the kept buildings are the same in each).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import numpy as np

from ..common.progress import ProgressCallback, substep
from ..graph.citygraph import CityGraph
from ..models.bvae_model import LoadedBVAE
from .layout import Layout, Stopwatch, complete_city, fill_kept_heights
from .options import GenerationOptions

#: the share of the progress a run's adaptation takes, where asked for
ADAPT_SHARE = 0.25
#: the share the kept buildings' heights take, where asked for
HEIGHTS_SHARE = 0.05


@dataclass
class LayoutRun:
    """A run's layouts (one per variant), how many kept buildings got a predicted height (None: not asked)
    and the lines its log reports (the adaptation's)."""

    layouts: List[Layout]
    filled: Optional[int] = None
    lines: List[str] = field(default_factory=list)


def run_layouts(graph: CityGraph, bvae: LoadedBVAE, gmae, options: GenerationOptions = GenerationOptions(),
                style=None, regenerate: Optional[np.ndarray] = None, timings: Optional[Dict[str, float]] = None,
                progress: Optional[ProgressCallback] = None,
                log: Callable[[str], None] = lambda line: None) -> LayoutRun:
    """Every layout ``options`` ask for (module docstring); ``log`` is given each line as it is known."""
    run, clock = LayoutRun([]), Stopwatch(timings)
    start, end = 0.0, 1.0 - (HEIGHTS_SHARE if options.fill_kept_heights else 0.0)
    if options.adapt and gmae is not None:
        from .adapt import AdaptConfig, adapted_if_enough
        gmae, _, line = adapted_if_enough(graph, bvae, gmae, AdaptConfig(seed=options.seed),
                                          substep(progress, 0.0, ADAPT_SHARE))
        run.lines.append(line)
        log(line)
        start = ADAPT_SHARE
        clock.lap("adapting the GMAE")
    share = (end - start) / options.variants
    for k in range(options.variants):
        part = substep(progress, start + k * share, start + (k + 1) * share)
        run.layouts.append(complete_city(graph, bvae, gmae, options.for_variant(k), style=style,
                                         regenerate=regenerate, timings=timings, progress=part))
    clock = Stopwatch(timings)
    if options.fill_kept_heights:
        (progress or (lambda *_: None))(end, "predicting missing heights of kept buildings")
        run.filled = fill_kept_heights(graph, run.layouts[0], bvae=bvae)
        for other in run.layouts[1:]:
            copy_kept_heights(run.layouts[0], other)
        clock.lap("kept buildings' missing heights")
    return run


def copy_kept_heights(source: Layout, target: Layout) -> None:
    """Give ``target``'s kept buildings the heights (and sources) of the same buildings in ``source``."""
    rows = {origin: k for k, origin in enumerate(source.origin) if origin >= 0}
    for k, origin in enumerate(target.origin):
        if origin >= 0:
            target.height[k] = source.height[rows[origin]]
            target.height_source[k] = source.height_source[rows[origin]]
