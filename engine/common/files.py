"""The files a command writes: checked against what it reads before any work, written complete or not at all.

Three promises live here, for the command line and the QGIS tools alike:

* **Inputs are never overwritten.** ``check_destinations`` compares every path a command will write (its
  outputs and the siblings it makes, such as a checkpoint) with every path it reads, by file identity
  (device and inode, so a symlink or a hard link to an input is caught too), before any work starts.
* **Destinations are usable.** The same check refuses a destination that is a directory, that lies in a
  folder that cannot be made or written (probed by creating a file there), or under ``/proc``, ``/sys`` or
  ``/dev``; it never leaves anything behind.
* **Complete or nothing.** ``atomic_path`` hands out a temporary name in the destination's folder that says
  what it is (``.NAME.coho-tmp-PID-TOKEN.EXT``) and renames it onto the destination only when the writer
  finished; on any error or interruption it is removed. A temporary file that a killed process (SIGKILL)
  left is removed by the next writer of the same destination, once the process named in it is gone, so
  concurrent writers each still end with a valid file.

``interruptible`` turns SIGTERM into ``Interrupted`` (a ``KeyboardInterrupt``, as Ctrl-C's SIGINT), so
that every ``finally`` runs and temporary files go; the command line ends with exit 130 or 143. The signal is
also kept as pending: Python swallows an exception raised while it runs a finaliser (``__del__``, e.g. a
shapely geometry's), so ``atomic_path`` renames nothing while a signal is pending and the command line checks
it once the command returns (``raise_if_interrupted``); a run whose every output was already complete when
the signal came ends as a success (``outputs_complete``).
"""

from __future__ import annotations

import json
import os
import re
import secrets
import signal
import stat
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Dict, Iterable, Iterator, List, Optional, Sequence, Set, Tuple

from .errors import InputError

#: what every temporary file's name carries, between the destination's name and the writer's process id
TEMP_MARK = ".coho-tmp-"
#: the files SQLite may keep beside a database while it is written
SQLITE_SIBLINGS = ("-journal", "-wal", "-shm")
#: folders whose entries are not files a user's output can be
SYSTEM_FOLDERS = ("/proc", "/sys", "/dev")

_live_temporaries: Set[str] = set()
_live_lock = threading.Lock()


@dataclass
class _RunState:
    """This run's signal state: the first SIGINT / SIGTERM (None: none yet); whether the run is ending (its
    result being reported: a signal is then only kept); the destinations it checked and those it completed."""
    pending: Optional[int] = None
    ending: bool = False
    planned: Set[str] = field(default_factory=set)
    written: Set[str] = field(default_factory=set)


_run = _RunState()


class Interrupted(KeyboardInterrupt):
    """The process was asked to stop (SIGINT or SIGTERM); ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


def identity(path: str) -> Optional[Tuple[int, int]]:
    """(device, inode) of the file ``path`` names, links followed; None if there is none."""
    try:
        status = os.stat(path)
    except (OSError, ValueError):
        return None
    return status.st_dev, status.st_ino


def same_file(a: str, b: str) -> bool:
    """Whether ``a`` and ``b`` name the same file: by identity when both exist, else by resolved path."""
    first, second = identity(a), identity(b)
    if first is not None and second is not None:
        return first == second
    return os.path.realpath(a) == os.path.realpath(b)


def _existing_ancestor(folder: str) -> str:
    while not os.path.exists(folder):
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    return folder


def _can_create_in(folder: str) -> bool:
    """Whether a file can be made in ``folder`` (tried: a permission check alone misses read-only mounts
    and says yes to root)."""
    probe = os.path.join(folder, f"{TEMP_MARK}probe-{os.getpid()}-{secrets.token_hex(4)}")
    try:
        descriptor = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError:
        return False
    os.close(descriptor)
    os.unlink(probe)
    return True


def check_destination(option: str, path: str) -> None:
    """Refuse (``InputError``) a destination that cannot take a file."""
    if not path or path.endswith(os.sep):
        raise InputError(f"{option} {path!r}: give a file name, not a folder")
    absolute = os.path.abspath(path)
    resolved = os.path.realpath(absolute)
    if any(resolved == top or resolved.startswith(top + os.sep) for top in SYSTEM_FOLDERS):
        raise InputError(f"{option} {path}: not a place for an output file")
    if os.path.isdir(absolute):
        raise InputError(f"{option} {path} is a folder; give a file name")
    if os.path.lexists(absolute) and not os.path.isfile(absolute):
        raise InputError(f"{option} {path} exists and is not a regular file")
    folder = os.path.dirname(absolute)
    existing = _existing_ancestor(folder)
    longest = len(os.path.basename(temporary_name(absolute)))          # the temporary name is the longer
    try:
        limit = os.pathconf(existing, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if longest > limit:
        raise InputError(f"{option} {path}: the file name is too long ({len(os.path.basename(absolute))} characters; "
                         f"at most {limit - (longest - len(os.path.basename(absolute)))} here)")
    if not os.path.isdir(existing):
        raise InputError(f"{option} {path}: {existing} is a file, so the folder {folder} cannot be made")
    if not _can_create_in(existing):
        raise InputError(f"{option} {path}: cannot write in {existing} (read-only or no permission)")
    if os.path.exists(absolute) and (not os.access(absolute, os.W_OK) or not os.stat(absolute).st_mode & 0o222):
        raise InputError(f"{option} {path} is read-only; it is not replaced")   # no write bit: also for root


def check_source(path: str) -> None:
    """Refuse (``InputError``) an input that is a FIFO, a device or a socket: reading one may wait for ever
    (a missing path is left to its reader, which names it)."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise InputError(f"{path} is not a regular file (a FIFO, a device or a socket); give a file")


def check_destinations(writes: Iterable[Tuple[str, Optional[str]]], reads: Iterable[Optional[str]]) -> None:
    """Before any work: every file in ``reads`` (None entries skipped) can be read without waiting
    (``check_source``), every (option, path) in ``writes`` (None: not written) is a usable destination, no
    two name the same file and none is a file in ``reads``."""
    inputs = [r for r in reads if r]
    for read in inputs:
        check_source(read)
    chosen: List[Tuple[str, str]] = []
    for option, path in writes:
        if path is None:
            continue
        check_destination(option, path)
        _run.planned.add(os.path.abspath(path))
        for read in inputs:
            if same_file(path, read):
                raise InputError(f"{option} {path} is the input {read}; inputs are never overwritten")
        for other_option, other in chosen:
            if same_file(path, other):
                raise InputError(f"{option} and {other_option} name the same file {path}")
        chosen.append((option, path))


def temporary_name(path: str) -> str:
    """A new temporary name beside ``path`` that names it, this process and its own extension."""
    folder, name = os.path.split(os.path.abspath(path))
    extension = os.path.splitext(name)[1]
    return os.path.join(folder, f".{name}{TEMP_MARK}{os.getpid()}-{secrets.token_hex(4)}{extension}")


def _temporary_pattern(path: str) -> "re.Pattern[str]":
    name = os.path.basename(path)
    return re.compile(re.escape(f".{name}{TEMP_MARK}") + r"(\d+)-[0-9a-f]+")


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:           # someone else's process
        return True
    return True


def remove_stale_temporaries(path: str) -> List[str]:
    """Remove the temporary files of ``path`` whose writer is gone (a SIGKILL leaves them); the removed."""
    folder = os.path.dirname(os.path.abspath(path))
    pattern = _temporary_pattern(path)
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        match = pattern.match(name)
        if match and not _process_alive(int(match.group(1))):
            try:
                os.unlink(os.path.join(folder, name))
                removed.append(name)
            except OSError:
                pass
    return removed


def _remove(temporary: str) -> None:
    for leftover in (temporary,) + tuple(temporary + s for s in SQLITE_SIBLINGS):
        try:
            os.unlink(leftover)
        except FileNotFoundError:
            pass
        except OSError:
            pass


def remove_live_temporaries() -> None:
    """Remove every temporary file this process is writing now (for a signal handler's last act)."""
    with _live_lock:
        pending = list(_live_temporaries)
        _live_temporaries.clear()
    for temporary in pending:
        _remove(temporary)


@contextmanager
def atomic_path(path: str) -> Iterator[str]:
    """A temporary path to write ``path``'s whole content to; renamed onto ``path`` when the block ends
    without an exception, removed otherwise. Missing folders are made; an ``OSError`` becomes an
    ``InputError`` that names the destination."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as err:
        raise InputError(f"{path}: cannot make its folder ({err.strerror or err})") from err
    remove_stale_temporaries(path)
    temporary = temporary_name(path)
    with _live_lock:
        _live_temporaries.add(temporary)
    try:
        yield temporary
        raise_if_interrupted()               # a signal whose Interrupted was swallowed: nothing is renamed
        os.replace(temporary, path)
        if os.path.abspath(path) in _run.planned:
            _run.written.add(os.path.abspath(path))
    except OSError as err:
        raise InputError(f"{path}: could not be written ({err.strerror or err})") from err
    finally:
        with _live_lock:
            _live_temporaries.discard(temporary)
        _remove(temporary)


def write_text(path: str, text: str) -> None:
    """``text`` to ``path``, complete or not at all."""
    with atomic_path(path) as temporary:
        with open(temporary, "w", encoding="utf-8") as handle:
            handle.write(text)


def write_json(path: str, data: Dict) -> None:
    """``data`` as indented JSON with sorted keys to ``path``, complete or not at all."""
    write_text(path, json.dumps(data, indent=2, sort_keys=True, default=_json_value))


def _json_value(value):
    import numpy as np
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON")


def raise_interrupted(signum, frame) -> None:
    """A signal handler: SIGINT and SIGTERM become ``Interrupted``, and the first is kept as pending (for
    ``raise_if_interrupted``); once the run is ending (``end_run``) a signal is only kept."""
    if _run.pending is None:
        _run.pending = signum
    if not _run.ending:
        raise Interrupted(signum)


def pending_interrupt() -> Optional[int]:
    """The signal that asked this run to stop, or None."""
    return _run.pending


def interrupt_behind(err: BaseException) -> Optional[int]:
    """The signal that ended a run that raised ``err``: ``err`` itself, an interrupt it was raised from or
    while handling (a second exception while an output was being removed; Python 3.11 wraps one raised
    while a class is made, in a dataclass field's ``__set_name__``, in a RuntimeError), or one whose
    ``Interrupted`` was swallowed; None if none."""
    seen: set = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return err.signum if isinstance(err, Interrupted) else signal.SIGINT
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return pending_interrupt()


def raise_if_interrupted() -> None:
    """Raise ``Interrupted`` when a signal came, even if its first ``Interrupted`` was swallowed."""
    if _run.pending is not None:
        raise Interrupted(_run.pending)


def start_run() -> None:
    """A new command starts: signals raise again, no destination is planned or written yet (a signal kept
    before, during the start-up, still counts)."""
    _run.ending, _run.planned, _run.written = False, set(), set()


def end_run() -> None:
    """The command's result is being reported: from now on a signal is only kept, never raised."""
    _run.ending = True


def clear_interrupt() -> None:
    """Forget the pending signal (the run it stopped has been reported)."""
    _run.pending = None


def outputs_complete() -> bool:
    """Whether this run checked destinations (``check_destinations``) and renamed every one of them into
    place: a signal after that interrupted no output."""
    return bool(_run.planned) and _run.planned <= _run.written


def quiet_swallowed_interrupts(unraisable) -> None:
    """A ``sys.unraisablehook``: an ``Interrupted`` swallowed in a finaliser says nothing (it stays pending,
    see ``raise_interrupted``); anything else is reported as Python does."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt):
        return
    sys.__unraisablehook__(unraisable)


@contextmanager
def interruptible(signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Inside the block SIGINT and SIGTERM raise ``Interrupted`` (main thread only); handlers restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, raise_interrupted) for s in signals}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
