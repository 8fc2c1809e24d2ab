"""The ``python3 -m engine`` command line: one sub-command a job, each with ``--help``.

Each command is a pair of functions in one of three modules, ``add_NAME`` (its options, registered with
``arguments.command``) and ``run_NAME``: ``prepare`` (data), ``models`` (training and judging the models)
and ``layouts`` (generation, evaluation, the probe). This module parses, runs and turns every failure
into one ``error:`` line and an exit status."""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
from typing import Optional, Sequence

from ..common.errors import InputError
from ..common.files import (clear_interrupt, end_run, interrupt_behind, interruptible, outputs_complete,
                            raise_if_interrupted, remove_live_temporaries, start_run)
from ..common.forked import WorkerError
from ..common.progress import TerminalBar
from .arguments import COMMANDS, CommandParser
from . import prepare, models, layouts  # noqa: F401  (each registers its commands, in this order)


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
                from ..common.runtime import use_threads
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


def _status_of(err: BaseException) -> int:
    """The exit status of a run that ended with ``err``, after its one ``error:`` line (none when a signal
    came once every output was complete: the run's work is done)."""
    signum = interrupt_behind(err)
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
