"""The dock in a real QGIS window (Xvfb), several runs in one QGIS session: each adds its layer, none
crashes QGIS (issue 23: the second run died in torch, and a Complete layout after Build city graph, both at
pybind11's thread state, ``coho_qgis.threads``), a run whose controls change
meanwhile still adds its result, and Cancel stops a run within a second, adding nothing: during the
generation steps, during decoding, and while completion encodes the existing blocks (issue 24); blocks
selected on the map are regenerated in variants, each added styled (issue 27).

One QGIS session (``dock_session.py``, about 50 s) serves the four tests; it runs the plugin from this
working tree, with the shipped models.
"""

import json
import os
import shutil
import subprocess

import pytest

from tests.conftest import QUEENS, ROOT, raw_file

SESSION_LIMIT_S = 300


@pytest.fixture(scope="module")
def session(tmp_path_factory, helsinki_pbf):
    if shutil.which("xvfb-run") is None or shutil.which("qgis") is None:
        pytest.skip("a real QGIS window needs qgis and xvfb-run (make setup installs both)")
    queens = raw_file(QUEENS)
    folder = tmp_path_factory.mktemp("qgis-session")
    plugins = folder / "profiles" / "default" / "python" / "plugins"
    plugins.mkdir(parents=True)
    (plugins / "coho_qgis").symlink_to(ROOT / "coho_qgis")
    (folder / "profiles" / "default" / "QGIS").mkdir()
    (folder / "profiles" / "default" / "QGIS" / "QGIS3.ini").write_text(
        "[PythonPlugins]\ncoho_qgis=true\n[migration]\nsettings=true\nfileVersion=3\n")
    report = folder / "report.json"
    env = {k: v for k, v in os.environ.items() if k != "QT_QPA_PLATFORM"}
    env.update(HOME=str(folder), COHO_SESSION_REPORT=str(report), COHO_HELSINKI=helsinki_pbf, COHO_QUEENS=queens,
               PYTHONFAULTHANDLER="1")
    command = ["xvfb-run", "-a", "-s", "-screen 0 1280x900x24", "qgis", "--profiles-path", str(folder), "--nologo",
               "--noversioncheck", "--code", str(ROOT / "tests" / "plugin" / "dock_session.py")]
    try:
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=SESSION_LIMIT_S)
        output, status = done.stdout + done.stderr, done.returncode
    except subprocess.TimeoutExpired as err:      # a hang (the crash's other face) ends here
        output, status = f"QGIS still ran after {SESSION_LIMIT_S} s: {err.stdout!s:.2000}", "timeout"
    result = json.loads(report.read_text()) if report.exists() else {}
    assert result.get("done") and not result.get("errors"), (
        f"QGIS status {status}; report {result}; its output ends: {output[-3000:]}")
    return result


def added(run):
    """The layers a run added: (name, features) in its 'after' list beyond its 'before' list."""
    after = [tuple(x) for x in run["after"]]
    for item in (tuple(x) for x in run["before"]):
        after.remove(item)
    return after


def test_five_runs_in_a_row_in_one_session_each_add_their_layers(session):
    runs = session["runs"]
    assert [r["tool"] for r in runs] == ["coho:buildcitygraph", "coho:completelayout", "coho:generatelayout",
                                         "coho:completelayout", "coho:generatelayout"]
    assert "blocks" in [name for name, _ in added(runs[0])], runs[0]
    # each run's layer named for its tool, a repeated name numbered, so that the runs can be told apart
    names = ["completed layout", "generated layout", "completed layout (2)", "generated layout (2)"]
    for run, name in zip(runs[1:], names):
        new = added(run)
        assert len(new) == 1 and new[0][0] == name and new[0][1] > 100, run
        assert any(line.startswith(f"Added {name}:") for line in run["log"]), run["log"]
    # the same completion, and the same generation, twice in one session: the same buildings
    counts = [added(run)[0][1] for run in runs[1:]]
    assert counts[0] == counts[2] and counts[1] == counts[3]
    # Generate ran while the Tool box said Build city graph: its own result was added all the same
    assert "blocks" not in [name for name, _ in added(runs[2])]


def test_blocks_selected_on_the_map_are_regenerated_in_two_styled_variants(session):
    """Issue 27 in a real window: each variant is added, graduated by height in 2D and extruded in 3D; the
    rest of the city (over 400 buildings kept) is in each."""
    run = session["regenerate"]
    assert run["selected"] == 5
    new = dict(added(run))
    assert sorted(new) == ["variant 1", "variant 2"] and min(new.values()) > 400, run
    assert run["styles"] == {"variant 1": ["graduatedSymbol", "vector"], "variant 2": ["graduatedSymbol", "vector"]}
    assert any(line.startswith("Added variant 2:") for line in run["log"]), run["log"]


def test_cancel_during_encoding_generation_and_decoding_stops_within_a_second_and_adds_nothing(session):
    cancels = session["cancels"]
    assert [c["stage"] for c in cancels] == ["generation step", "decoding", "encoding blocks"]
    for record in cancels:
        label = "Complete layout" if record["tool"] == "coho:completelayout" else "Generate layout"
        assert record["cancelled"], record
        assert record["seconds"] is not None and record["seconds"] < 1.0, record
        assert record["after"] == record["before"], record                  # no layer, not even a part
        assert record["log"][-1] == f"{label} cancelled; nothing was added.", record["log"]
        assert 30 <= record["progress_at_cancel"] < 90, record          # during generation, before writing
    # completion's first stage, encoding the existing blocks (seconds on Queens), is cancelled there
    assert cancels[2]["progress_at_cancel"] < 34 and "generation step 1 of 12" not in cancels[2]["texts"]
    # the bar moves on through the generation steps into decoding (it no longer waits at one value)
    assert cancels[1]["progress_at_cancel"] > cancels[0]["progress_at_cancel"] + 10
    assert sum(t.startswith("generation step") for t in cancels[1]["texts"]) == 12


def test_the_first_completion_does_not_freeze_the_window(session):
    """The dock imports torch ahead on a thread of its own once it is shown (``threads.preload``): the first
    Complete layout, which imported it on the main thread before (the window frozen 1.8 s here), finds it
    loaded, and the window's main thread answers within a second through every run (its heartbeat's
    longest gap; 0.03 s in that completion, 0.9 s while the first run overlapped the imports ahead)."""
    runs = session["runs"]
    assert runs[1]["tool"] == "coho:completelayout" and runs[1]["torch_loaded_before"], runs[1]
    assert runs[1]["longest_pause_s"] < 0.5, runs[1]
    assert max(run["longest_pause_s"] for run in runs) < 1.5, [run["longest_pause_s"] for run in runs]
