"""Interrupts that Python nearly loses (issue 23): a SIGINT / SIGTERM whose ``Interrupted`` is swallowed in a
finaliser, a second exception or a second signal while the first interrupt is being handled, and a signal in
the last moments of a run. Each ends with the whole output and exit 0, or with no output, exit 130 / 143 and
one ``error:`` line; never half a file, a temporary file or a traceback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from engine import cli
from engine.common.files import raise_interrupted
from tests.conftest import ROOT, digest
from tests.engine.cli_cases import assert_one_error_line, temporaries
from tests.engine.vectors import grid_city_sources


@pytest.fixture(scope="module")
def city(tmp_path_factory) -> Path:
    """A 4 x 4 block grid with houses in every other block, as 'prepare' writes it."""
    from engine.graph.citygraph import prepare
    from engine.graph.graph_file import write_city_graph
    folder = tmp_path_factory.mktemp("interrupts")
    roads, buildings = grid_city_sources(folder)
    path = folder / "city.gpkg"
    write_city_graph(prepare([roads, buildings], name="grid"), str(path))
    return path


class SignalledWhileFinalised:
    """An object whose finaliser is hit by a SIGTERM, as a shapely geometry's may be: Python reports the
    handler's ``Interrupted`` as "Exception ignored in ..." and the run goes on."""

    def __del__(self) -> None:
        os.kill(os.getpid(), signal.SIGTERM)


def _error_lines(stderr: str) -> list:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def _then(function, after):
    """``function`` that calls ``after`` (with its result) before returning it."""
    def wrapped(*args, **kwargs):
        result = function(*args, **kwargs)
        after(result)
        return result
    return wrapped


@pytest.fixture
def signal_handlers():
    """SIGINT and SIGTERM handled as ``python3 -m engine`` handles them from its first line, restored after."""
    previous = {s: signal.signal(s, raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for signum, handler in previous.items():
        signal.signal(signum, handler)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_an_interrupt_swallowed_in_a_finaliser_still_ends_the_run(city, tmp_path, monkeypatch, capsys):
    import engine.evaluation.codec_eval
    monkeypatch.setattr(engine.evaluation.codec_eval, "evaluate_codec",
                        _then(engine.evaluation.codec_eval.evaluate_codec, lambda result: SignalledWhileFinalised()))
    out = tmp_path / "codec.json"
    status = cli.main(["codec-eval", str(city), "--json", str(out), "--quiet"])
    assert status == 143
    assert _error_lines(capsys.readouterr().err) == [
        "error: interrupted by SIGTERM; every file not yet complete was removed"]
    assert os.listdir(tmp_path) == []


def test_a_second_exception_while_an_output_is_written_is_still_the_interrupt(city, tmp_path, monkeypatch,
                                                                              capsys):
    """The interrupt lands while the PNG is half written, and closing the figure then fails too: the run is
    still the interrupted one (not an engine failure), and the half PNG goes."""
    import engine.evaluation.plots

    def interrupted_plot(graph, decoded, path):
        Path(path).write_bytes(b"\x89PNG half")
        try:
            os.kill(os.getpid(), signal.SIGTERM)
        finally:
            raise RuntimeError("the figure could not be closed")

    monkeypatch.setattr(engine.evaluation.plots, "plot_round_trip", interrupted_plot)
    status = cli.main(["codec-eval", str(city), "--png", str(tmp_path / "map.png"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 143, err
    assert len(_error_lines(err)) == 1 and "interrupted by SIGTERM" in err and "Traceback" not in err
    assert os.listdir(tmp_path) == []


def test_a_second_signal_while_the_first_is_reported_is_only_kept(city, tmp_path, monkeypatch, capsys,
                                                                  signal_handlers):
    """Ctrl-C twice: the second lands while the first one's temporary files are being removed."""
    import engine.evaluation.codec_eval

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)

    removing = cli.remove_live_temporaries
    monkeypatch.setattr(engine.evaluation.codec_eval, "evaluate_codec", interrupted)
    monkeypatch.setattr(cli, "remove_live_temporaries", lambda: (os.kill(os.getpid(), signal.SIGINT), removing()))
    status = cli.main(["codec-eval", str(city), "--json", str(tmp_path / "codec.json"), "--quiet"])
    assert status == 130
    assert len(_error_lines(capsys.readouterr().err)) == 1
    assert os.listdir(tmp_path) == []


def test_a_signal_once_every_output_is_complete_is_a_success(city, tmp_path, monkeypatch, capsys, signal_handlers):
    """A SIGTERM while the summary is printed, after the city graph was renamed into place: the work is done,
    the file is whole, the exit status says so."""
    from engine.cli import prepare as prepare_commands
    monkeypatch.setattr(prepare_commands, "print_table", lambda title, rows: os.kill(os.getpid(), signal.SIGTERM))
    out = tmp_path / "again.gpkg"
    status = cli.main(["prepare", str(city.parent / "roads.gpkg"), str(city.parent / "buildings.gpkg"),
                       "-o", str(out), "--quiet"])
    assert status == 0 and _error_lines(capsys.readouterr().err) == []
    from engine.graph.graph_file import read_city_graph
    assert read_city_graph(str(out)).n_blocks == read_city_graph(str(city)).n_blocks
    assert temporaries(tmp_path) == []


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_swallowed_interrupt_of_a_run_that_writes_nothing_is_reported(city, monkeypatch, capsys):
    """codec-eval without outputs: an interrupt swallowed while it scores ends as interrupted, not with the
    scores printed and exit 0."""
    import engine.evaluation.codec_eval
    monkeypatch.setattr(engine.evaluation.codec_eval, "evaluate_codec",
                        _then(engine.evaluation.codec_eval.evaluate_codec, lambda result: SignalledWhileFinalised()))
    assert cli.main(["codec-eval", str(city), "--quiet"]) == 143
    assert len(_error_lines(capsys.readouterr().err)) == 1


#: run ``python3 -m engine`` with codec-eval's scoring followed by a finaliser that a SIGTERM hits
_SWALLOWED = """
import os, runpy, signal, sys
import engine.evaluation.codec_eval as codec_eval
scores = codec_eval.evaluate_codec
class Finalised:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
def scored(*args, **kwargs):
    result = scores(*args, **kwargs)
    Finalised()
    return result
codec_eval.evaluate_codec = scored
sys.argv = ["engine"] + sys.argv[1:]
runpy.run_module("engine", run_name="__main__", alter_sys=True)
"""


def test_a_swallowed_interrupt_through_the_command_line(city, tmp_path):
    before = digest(str(city))
    out = tmp_path / "codec.json"
    result = subprocess.run([sys.executable, "-c", _SWALLOWED, "codec-eval", str(city), "--json", str(out),
                             "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert_one_error_line(result, 143, match="interrupted by SIGTERM")
    assert "Exception ignored" not in result.stderr, result.stderr
    assert os.listdir(tmp_path) == [] and digest(str(city)) == before


def test_a_sigterm_in_the_last_moments_leaves_all_or_nothing(city, tmp_path):
    """SIGTERM at times around the end of a real run (measured first): the JSON whole and exit 0, or no JSON
    and exit 143 with one error line; never half a file, a temporary file or a traceback."""
    def start(out: Path) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "engine", "codec-eval", str(city), "--json", str(out),
                                 "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    began = time.monotonic()
    process = start(tmp_path / "whole.json")
    process.communicate(timeout=300)
    assert process.returncode == 0
    whole = json.loads((tmp_path / "whole.json").read_text())
    took = time.monotonic() - began
    outcomes = set()
    for k, share in enumerate((0.7, 0.85, 0.95, 1.0, 1.1)):
        folder = tmp_path / f"run{k}"
        folder.mkdir()
        out = folder / "codec.json"
        process = start(out)
        time.sleep(took * share)
        process.send_signal(signal.SIGTERM)
        stdout, stderr = process.communicate(timeout=300)
        assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
        assert temporaries(folder) == []
        if process.returncode == 0:
            assert json.loads(out.read_text()) == whole and _error_lines(stderr) == []
        else:
            assert process.returncode == 143, (process.returncode, stderr)
            assert not out.exists() and len(_error_lines(stderr)) == 1, stderr
        outcomes.add(process.returncode)
    assert outcomes <= {0, 143}


#: ``python3 -m engine`` whose import of the command line meets a SIGTERM inside a class's making (a
#: dataclass field's ``__set_name__``), which Python 3.11 raises as a RuntimeError from the Interrupted
_WRAPPED_AT_START = """
import runpy, signal, sys
from engine.common.files import Interrupted

class Interrupting:
    def __set_name__(self, owner, name):
        raise Interrupted(signal.SIGTERM)

class Finder:
    def find_spec(self, name, path, target=None):
        if name == "engine.cli":
            type("Made", (), {"field": Interrupting()})
        return None

sys.meta_path.insert(0, Finder())
sys.argv = ["engine", "--help"]
runpy.run_module("engine", run_name="__main__")
"""


def test_an_interrupt_wrapped_by_python_during_start_up_is_one_error_line():
    done = subprocess.run([sys.executable, "-c", _WRAPPED_AT_START], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 143 and "Traceback" not in done.stderr, done.stderr
    assert _error_lines(done.stderr) == ["error: interrupted by SIGTERM while starting; nothing was written"]
