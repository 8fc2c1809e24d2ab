"""What the sub-commands share: their registry (``command``), a parser whose errors are one ``error:`` line,
argparse types that refuse what is not finite or in range, and the model options."""

from __future__ import annotations

import argparse
import sys

import numpy as np
from typing import Callable, Dict, List, Optional, Tuple

from ..common.progress import TerminalBar
from ..common.resources import shipped_model
from ..reading.ogr_layers import split_uri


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


def bbox_degrees(text: str):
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


def finite_number(low: Optional[float] = None, high: Optional[float] = None, above: bool = False) -> Callable[[str], float]:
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


def whole_number(low: int = 1, high: Optional[int] = None) -> Callable[[str], int]:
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
seed_number = whole_number(0, MAX_SEED)
positive_number = finite_number(0.0)


def block_ids(text: str) -> List[int]:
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


def file_of(uri: Optional[str]) -> Optional[str]:
    """The file of an OGR source (``PATH|layername=...``), or None."""
    return split_uri(uri)[0] if uri else None


def print_table(title: str, rows: Dict[str, object]) -> None:
    print(title)
    width = max(len(k) for k in rows)
    for key, value in rows.items():
        text = f"{value:.3f}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {text}")


def add_model_arguments(p) -> None:
    p.add_argument("--model", metavar="GMAE.pt", help="GMAE model (default: the shipped one)")
    p.add_argument("--bvae", metavar="BVAE.pt", help="block VAE model (default: the shipped one)")


def model_paths(args) -> List[str]:
    """The block VAE and GMAE files ``--bvae`` / ``--model`` name, or the shipped ones."""
    return [args.bvae or shipped_model("bvae.pt"), args.model or shipped_model("gmae.pt")]


def load_models(args, gmae_needed: bool = True):
    """The (block VAE, GMAE) of ``--bvae`` / ``--model``, the shipped ones by default; GMAE None if not needed."""
    from ..models.bvae_model import load_model
    from ..models.gmae_model import load_gmae
    bvae_path = args.bvae or shipped_model("bvae.pt")
    bvae = load_model(bvae_path)
    if not gmae_needed:
        return bvae, None
    # a GMAE only with the block VAE whose codes it was trained on (gmae_model.check_pair)
    return bvae, load_gmae(args.model or shipped_model("gmae.pt"), bvae=bvae, bvae_path=bvae_path)


def print_line(line: str) -> None:
    TerminalBar.end_open_lines()
    print(line, flush=True)
