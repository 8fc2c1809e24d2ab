"""The options of a generation or completion run, with their defaults, in one place.

``GenerationOptions`` is built once by the command line (``cli.layouts.generation_options``) and once by the Processing
tools (``LayoutTool.generation_options``; the dock passes Processing parameters), and passed down whole to
``layout.complete_city``, which hands the GMAE's part to ``generate.scheduled_generation``. A new option is a
field here plus its two bindings. This module imports neither torch nor QGIS, so that the plugin reads the
defaults and choices without loading the models.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

from ..common.errors import InputError

#: how blocks get their codes: COHO's GMAE, or a baseline
METHODS = ("gmae", "random", "copy", "independent")
#: the share of the blocks accepted after each step (``generate.accepted_share``)
SCHEDULES = ("cosine", "linear", "log")
#: where the GMAE's accepted codes come from: the most likely of the real codes of the ``CANDIDATES`` known
#: blocks most similar in shape (the default: docs/gmae.md), or bins drawn per dimension (COHO's sampling,
#: and what a style city's super nodes steer)
CODE_SOURCES = ("pool", "bins")
CANDIDATES = 4
#: ``copy`` draws one of the COPY_CANDIDATES shape-nearest known blocks; 1: the nearest (more, with
#: ``--candidates``: the code pool's candidates without the GMAE's choice, an ablation)
COPY_CANDIDATES = 1
#: Gumbel noise on the confidence ranking, in units of the step's score spread, annealed to 0 at t = T
#: (MaskGIT's choice temperature); 3 gave the smallest |CTS| on Queens' test cells among 0, 1, 3 and 10
#: (0.2.0; docs/gmae.md, "Design choices and why")
CHOICE_NOISE = 3.0
#: super nodes per generated block when a style city is given (``style_strength``; 0 without one)
STYLE_STRENGTH = 4
#: most variants one run writes
MAX_VARIANTS = 50
#: the typical heights (m) a user may give generated buildings (``typical_height``): a shed's to a tower district's
TYPICAL_HEIGHT_RANGE = (2.0, 150.0)


@dataclass(frozen=True)
class GenerationOptions:
    """How a run generates (checked when built: a wrong value is an ``InputError``).

    Which blocks: ``keep_existing`` (completion: every block with buildings is a prior) or ``prior_fraction``
    (that share of them, drawn under the seed; 0: from roads alone); ``fill_open_space``: generate the blocks
    the data marks as open space too; ``fill_empty``: in a redesign, generate the area's known-empty blocks.
    How: ``method``, ``steps`` (T) and ``schedule``, ``seed``, ``codes_from`` (None: ``pool``, or ``bins``
    when a style steers), ``candidates`` (None: ``CANDIDATES``, ``COPY_CANDIDATES`` for copy),
    ``choice_noise``, ``temperature``, ``style_strength`` (super nodes per style code; 0 without a style),
    ``adapt`` (fine-tune the GMAE on the city's known blocks first). The output: ``tidy`` footprints,
    ``calibrate_heights`` of generated buildings (or ``typical_height``, m: their median, whatever the city
    knows, in place of the calibration or the block VAE's heights), ``fill_kept_heights`` of kept ones, ``variants`` layouts
    from seeds ``seed`` .. ``seed + variants - 1``, decoded in up to ``workers`` processes.
    """

    keep_existing: bool = True
    prior_fraction: Optional[float] = None
    fill_open_space: bool = False
    fill_empty: bool = False
    method: str = "gmae"
    steps: int = 12
    schedule: str = "cosine"
    seed: int = 0
    codes_from: Optional[str] = None
    candidates: Optional[int] = None
    choice_noise: float = CHOICE_NOISE
    temperature: float = 1.0
    style_strength: int = 0
    adapt: bool = False
    tidy: bool = True
    calibrate_heights: bool = True
    typical_height: Optional[float] = None
    fill_kept_heights: bool = True
    variants: int = 1
    workers: int = 1

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}: one of {', '.join(METHODS)}")
        if self.schedule not in SCHEDULES:
            raise InputError(f"unknown schedule {self.schedule!r}: one of {', '.join(SCHEDULES)}")
        if self.codes_from is not None and self.codes_from not in CODE_SOURCES:
            raise InputError(f"unknown code source {self.codes_from!r}: one of {', '.join(CODE_SOURCES)}")
        if self.prior_fraction is not None and not 0.0 <= self.prior_fraction <= 1.0:
            raise InputError(f"the prior fraction must be from 0 to 1, not {self.prior_fraction}")
        for name, least in (("steps", 1), ("candidates", 1), ("workers", 1), ("variants", 1), ("seed", 0),
                            ("style_strength", 0)):
            value = getattr(self, name)
            if value is not None and value < least:
                raise InputError(f"--{name.replace('_', '-')} must be at least {least}, not {value}")
        if self.variants > MAX_VARIANTS:
            raise InputError(f"--variants must be at most {MAX_VARIANTS}, not {self.variants}")
        low, high = TYPICAL_HEIGHT_RANGE
        if self.typical_height is not None and not low <= self.typical_height <= high:
            raise InputError(f"the typical height must be from {low:g} to {high:g} m, not {self.typical_height}")
        if self.choice_noise < 0 or self.temperature <= 0:
            raise InputError("the choice noise must be at least 0 and the temperature above 0")

    @property
    def pool_candidates(self) -> int:
        """The candidates the code pool or ``copy`` draws from."""
        if self.candidates is not None:
            return self.candidates
        return COPY_CANDIDATES if self.method == "copy" else CANDIDATES

    def code_source(self, steered: bool) -> str:
        """``codes_from``, or its default: ``bins`` when a style steers generation, else ``pool``."""
        return self.codes_from or ("bins" if steered else "pool")

    def for_variant(self, variant: int) -> "GenerationOptions":
        """The options of variant ``variant`` (0, 1, ...): its seed is ``seed + variant``."""
        return replace(self, seed=self.seed + variant)

    def but(self, **changes) -> "GenerationOptions":
        """These options with ``changes`` (checked again)."""
        return replace(self, **changes)
