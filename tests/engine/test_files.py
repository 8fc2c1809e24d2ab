"""engine.common.files: destinations checked by identity, files written complete or not at all."""

from __future__ import annotations

import json
import os
import signal
import sys
from unittest import mock

import pytest

from engine.common.errors import InputError
from engine.common.files import (Interrupted, atomic_path, check_destinations, clear_interrupt, end_run,
                                 interruptible, outputs_complete, pending_interrupt, quiet_swallowed_interrupts,
                                 raise_interrupted, remove_stale_temporaries, same_file, start_run,
                                 temporary_name, write_json, write_text)


def test_a_failed_writer_leaves_neither_file_nor_temporary(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("the previous complete version")
    with pytest.raises(RuntimeError):
        with atomic_path(str(target)) as temporary:
            with open(temporary, "w") as handle:
                handle.write("half")
            raise RuntimeError("the writer failed")
    assert target.read_text() == "the previous complete version"
    assert os.listdir(tmp_path) == ["out.json"]


def test_an_interruption_while_writing_leaves_the_old_file(tmp_path):
    target = tmp_path / "map.png"
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(str(target)) as temporary:
            open(temporary, "wb").write(b"\x89PNG half")
            raise Interrupted(15)
    assert os.listdir(tmp_path) == []


def test_write_json_is_complete_and_names_its_temporary(tmp_path):
    target = tmp_path / "sub" / "scores.json"
    write_json(str(target), {"b": 1, "a": [1.5]})
    assert json.loads(target.read_text()) == {"a": [1.5], "b": 1}
    name = os.path.basename(temporary_name(str(target)))
    assert name.startswith(".scores.json.coho-tmp-") and f"-{os.getpid()}-" in name and name.endswith(".json")


def test_identity_catches_links_and_new_paths(tmp_path):
    real = tmp_path / "city.gpkg"
    real.write_bytes(b"x")
    (tmp_path / "soft.gpkg").symlink_to(real)
    os.link(real, tmp_path / "hard.gpkg")
    assert same_file(str(tmp_path / "soft.gpkg"), str(real)) and same_file(str(tmp_path / "hard.gpkg"), str(real))
    assert same_file(str(tmp_path / "a" / ".." / "new.gpkg"), str(tmp_path / "new.gpkg"))
    assert not same_file(str(tmp_path / "new.gpkg"), str(real))
    with pytest.raises(InputError, match="never overwritten"):
        check_destinations([("--png", str(tmp_path / "hard.gpkg"))], [str(real)])
    check_destinations([("-o", str(tmp_path / "new" / "out.gpkg")), ("--json", None)], [str(real)])
    assert sorted(os.listdir(tmp_path)) == ["city.gpkg", "hard.gpkg", "soft.gpkg"]     # the check made nothing


def test_only_a_gone_writers_temporary_is_removed(tmp_path):
    target = tmp_path / "out.gpkg"
    dead = tmp_path / ".out.gpkg.coho-tmp-999999999-00000000.gpkg"
    alive = tmp_path / f".out.gpkg.coho-tmp-{os.getppid()}-00000000.gpkg"
    other = tmp_path / ".other.gpkg.coho-tmp-999999999-00000000.gpkg"
    for path in (dead, alive, other):
        path.write_bytes(b"")
    assert remove_stale_temporaries(str(target)) == [dead.name]
    assert sorted(os.listdir(tmp_path)) == sorted([alive.name, other.name])


class _SignalledWhileFinalised:
    """An object whose finaliser is hit by a SIGTERM, as a shapely geometry's may be: Python reports the
    handler's ``Interrupted`` as "Exception ignored" and goes on."""

    def __del__(self) -> None:
        os.kill(os.getpid(), signal.SIGTERM)


@pytest.fixture
def fresh_run():
    """A run's signal state from its start, reset after."""
    start_run()
    clear_interrupt()
    yield
    end_run()
    clear_interrupt()


def test_an_interrupt_swallowed_in_a_finaliser_renames_nothing(tmp_path, fresh_run):
    target = tmp_path / "scores.json"
    with pytest.raises(Interrupted) as raised, mock.patch.object(sys, "unraisablehook", quiet_swallowed_interrupts):
        with interruptible():
            with atomic_path(str(target)) as temporary:
                with open(temporary, "w") as handle:
                    handle.write("complete, but written after the signal")
                _SignalledWhileFinalised()           # made and finalised at once: the interrupt is swallowed
                assert pending_interrupt() == signal.SIGTERM
    assert raised.value.exit_status == 143
    assert os.listdir(tmp_path) == []


def test_a_signal_once_the_run_is_ending_is_only_kept(fresh_run):
    end_run()
    raise_interrupted(signal.SIGINT, None)               # no Interrupted: the result is being reported
    assert pending_interrupt() == signal.SIGINT
    start_run()
    with pytest.raises(Interrupted):
        raise_interrupted(signal.SIGTERM, None)
    assert pending_interrupt() == signal.SIGINT          # the first signal is the one reported


def test_outputs_are_complete_once_every_checked_destination_is_written(tmp_path, fresh_run):
    first, second = tmp_path / "a.json", tmp_path / "b.png"
    assert not outputs_complete()                        # nothing checked: no output to speak of
    check_destinations([("-o", str(first)), ("--png", str(second)), ("--json", None)], [])
    write_text(str(first), "a")
    assert not outputs_complete()
    write_text(str(second), "b")
    assert outputs_complete()


def test_an_interrupt_that_python_wrapped_while_a_class_was_made_is_found():
    """A SIGTERM during start-up can land in a dataclass field's ``__set_name__``; Python 3.11 raises a
    RuntimeError from it, which ``python3 -m engine`` (and the command line's exit status) must still read
    as the interrupt: one ``error:`` line and 143, not a traceback (a flaky failure of
    ``test_interrupts_pending.test_a_sigterm_in_the_last_moments_leaves_all_or_nothing``)."""
    import signal
    from engine.common.files import Interrupted, interrupt_behind

    class Interrupting:
        def __set_name__(self, owner, name):
            raise Interrupted(signal.SIGTERM)

    try:
        type("Made", (), {"field": Interrupting()})
    except BaseException as err:  # noqa: BLE001  (RuntimeError on 3.11, the Interrupted itself later)
        made = err
    assert interrupt_behind(made) == signal.SIGTERM
    assert interrupt_behind(ValueError("no interrupt behind it")) is None
