"""What a command writes: never an input (whatever option names it, through a link too), never a
destination found unusable only after the work, never half a file, not even when it is interrupted; and
option values out of range refused up front with one ``error:`` line."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from shapely.geometry import box

from engine.common.resources import shipped_model
from tests.conftest import ROOT, digest
from tests.engine.cli_cases import assert_one_error_line, assert_refused, run_cli, temporaries
from tests.engine.vectors import grid_city_sources, grid_roads, write_layer



@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A small city graph, a layout of it, copies of the shipped models and label polygons, in one folder."""
    folder = tmp_path_factory.mktemp("hostile")
    roads, buildings = grid_city_sources(folder)
    city = folder / "city.gpkg"
    result = run_cli("prepare", roads, buildings, "-o", city, "--quiet")
    assert result.returncode == 0, result.stderr
    layout = folder / "layout.gpkg"
    result = run_cli("generate", city, "-o", layout, "--prior-fraction", "0.5", "--steps", "2")
    assert result.returncode == 0, result.stderr
    shutil.copy(shipped_model("bvae.pt"), folder / "bvae.pt")
    shutil.copy(shipped_model("gmae.pt"), folder / "gmae.pt")
    labels = write_layer(str(folder / "tracts.gpkg"), [box(599990, 4499990, 600410, 4500410)],
                         fields={"income": [1.0]})
    return {"folder": folder, "roads": Path(roads), "buildings": Path(buildings), "city": city, "layout": layout,
            "bvae": folder / "bvae.pt", "gmae": folder / "gmae.pt", "labels": Path(labels)}


def _inputs(files):
    return [files[k] for k in ("roads", "buildings", "city", "layout", "bvae", "gmae", "labels")] + \
        [Path(shipped_model("bvae.pt")), Path(shipped_model("gmae.pt"))]


#: (name, arguments with {key} for the fixture's files and {out} for a fresh path in its folder)
INPUT_AS_OUTPUT = [
    ("prepare -o a source", "prepare {roads} {buildings} -o {buildings}"),
    ("codec-eval --json the city", "codec-eval {city} --json {city}"),
    ("codec-eval --decoded the city", "codec-eval {city} --decoded {city}"),
    ("codec-eval --png the city", "codec-eval {city} --png {city}"),
    ("generate -o the city", "generate {city} -o {city}"),
    ("generate --png the city", "generate {city} -o {out}.gpkg --png {city}"),
    ("generate --timings the city", "generate {city} -o {out}.gpkg --timings {city}"),
    ("generate -o the style city", "generate {city} -o {layout} --style-from {layout}"),
    ("generate -o the --bvae", "generate {city} -o {bvae} --bvae {bvae}"),
    ("generate -o the --model", "generate {city} -o {gmae} --model {gmae}"),
    ("generate --png the shipped GMAE", "generate {city} -o {out}.gpkg --png " + shipped_model("gmae.pt")),
    ("generate --timings the shipped block VAE", "generate {city} -o {out}.gpkg --timings "
     + shipped_model("bvae.pt")),
    ("evaluate --json the real city", "evaluate --real {city} --generated {layout} --json {city}"),
    ("evaluate --json the layout", "evaluate --real {city} --generated {layout} --json {layout}"),
    ("plot -o the city", "plot {city} {layout} -o {city}"),
    ("plot -o a layout", "plot {city} {layout} -o {layout}"),
    ("bvae-eval --json the model", "bvae-eval {city} --model {bvae} --json {bvae}"),
    ("bvae-eval --json the city", "bvae-eval {city} --model {bvae} --json {city}"),
    ("probe --json the city", "probe {city} --labels {labels} --field income -o {out}.gpkg --json {city}"),
    ("probe -o the labels", "probe {city} --labels {labels} --field income -o {labels}"),
    ("probe -o the shipped GMAE", "probe {city} --labels {labels} --field income -o " + shipped_model("gmae.pt")),
    ("train-bvae -o the city", "train-bvae {city} -o {city}"),
    ("train-bvae --log the city", "train-bvae {city} -o {out}.pt --log {city}"),
    ("train-bvae --checkpoint the city", "train-bvae {city} -o {out}.pt --checkpoint {city}"),
    ("train-bvae --dataset the city", "train-bvae {city} -o {out}.pt --dataset {city}"),
    ("train-gmae -o the --bvae", "train-gmae {city} --bvae {bvae} -o {bvae}"),
    ("train-gmae -o the city", "train-gmae {city} --bvae {bvae} -o {city}"),
    ("train-gmae --log the city", "train-gmae {city} --bvae {bvae} -o {out}.pt --log {city}"),
    ("train-gmae --checkpoint the --bvae", "train-gmae {city} --bvae {bvae} -o {out}.pt --checkpoint {bvae}"),
    ("two outputs, one file", "generate {city} -o {out}.gpkg --png {out}.gpkg"),
    ("model and checkpoint one file", "train-bvae {city} -o {out}.pt --checkpoint {out}.pt"),
]


def _args(template: str, files, out: Path):
    return [part.format(out=out, **files) for part in template.split()]


@pytest.mark.parametrize("name,template", INPUT_AS_OUTPUT, ids=[c[0] for c in INPUT_AS_OUTPUT])
def test_an_input_is_never_an_output(files, name, template):
    out = files["folder"] / "fresh"
    assert_refused(_args(template, files, out), _inputs(files), [Path(f"{out}.gpkg"), Path(f"{out}.pt")],
                   match="never overwritten" if "one file" not in name else "same file")


def test_the_default_checkpoint_beside_the_model_is_checked(files):
    """``-o M.pt`` checkpoints to ``M.pt.ckpt``: a city of that name is an input and is refused."""
    city = files["folder"] / "model.pt.ckpt"
    shutil.copy(files["city"], city)
    assert_refused(["train-bvae", city, "-o", files["folder"] / "model.pt"], [city], [files["folder"] / "model.pt"],
                   match="--checkpoint")


def test_links_to_an_input_are_the_input(files):
    folder = files["folder"]
    soft, hard = folder / "soft.gpkg", folder / "hard.gpkg"
    for link in (soft, hard):
        if link.exists() or link.is_symlink():
            link.unlink()
    soft.symlink_to(files["city"])
    os.link(files["city"], hard)
    for link in (soft, hard):
        assert_refused(["generate", files["city"], "-o", files["folder"] / "x.gpkg", "--png", link],
                       _inputs(files), [folder / "x.gpkg"], match="never overwritten")
        assert_refused(["evaluate", "--real", files["city"], "--generated", files["layout"], "--json", link],
                       _inputs(files), match="never overwritten")


#: unusable destinations, refused before the work starts
DESTINATIONS = [
    ("-o a folder", "generate {city} -o {folder}", "folder"),
    ("-o ending in a slash", "generate {city} -o {folder}/new/", "not a folder"),
    ("-o in /proc", "generate {city} -o /proc/coho.gpkg", "not a place"),
    ("--json in /sys", "evaluate --real {city} --generated {layout} --json /sys/coho.json", "not a place"),
    ("--png to /dev/null", "codec-eval {city} --png /dev/null", "not a place"),
    ("--json under a file", "codec-eval {city} --json {city}/x/codec.json", "is a file"),
    ("--png a folder", "generate {city} -o {out}.gpkg --png {folder}", "folder"),
    ("--timings under a file", "generate {city} -o {out}.gpkg --timings {layout}/t.json", "is a file"),
    ("--log a folder", "train-gmae {city} --bvae {bvae} -o {out}.pt --log {folder}", "folder"),
    ("prepare -o under a file", "prepare {roads} -o {roads}/city.gpkg", "is a file"),
]


@pytest.mark.parametrize("name,template,match", DESTINATIONS, ids=[c[0] for c in DESTINATIONS])
def test_unusable_destinations_are_refused_up_front(files, name, template, match):
    out = files["folder"] / "fresh"
    start = time.monotonic()
    assert_refused(_args(template, files, out), _inputs(files), [Path(f"{out}.gpkg"), Path(f"{out}.pt")],
                   match=match)
    assert time.monotonic() - start < 20          # refused before any work (start-up and torch's import only)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in read-only folders")
def test_a_read_only_folder_is_refused_up_front(files, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert_refused(["generate", files["city"], "-o", locked / "out.gpkg"], _inputs(files),
                       [locked / "out.gpkg"], match="cannot write")
    finally:
        locked.chmod(0o755)


#: option values that would crash later or silently change the result
BAD_OPTIONS = [
    ("--seed -1", "generate {city} -o {out}.gpkg --seed -1"),
    ("--seed 2**70", "generate {city} -o {out}.gpkg --seed 1180591620717411303424"),
    ("--seed text", "probe {city} --labels {labels} --field income -o {out}.gpkg --seed x"),
    ("--steps 0", "generate {city} -o {out}.gpkg --steps 0"),
    ("--prior-fraction 1.5", "generate {city} -o {out}.gpkg --prior-fraction 1.5"),
    ("--prior-fraction nan", "generate {city} -o {out}.gpkg --prior-fraction nan"),
    ("--choice-noise nan", "generate {city} -o {out}.gpkg --choice-noise nan"),
    ("--choice-noise -1", "generate {city} -o {out}.gpkg --choice-noise -1"),
    ("--candidates 0", "generate {city} -o {out}.gpkg --candidates 0"),
    ("--workers 0", "generate {city} -o {out}.gpkg --workers 0"),
    ("--style-blocks abc", "generate {city} -o {out}.gpkg --style-from {city} --style-blocks abc"),
    ("--style-blocks alone", "generate {city} -o {out}.gpkg --style-blocks 1,2"),
    ("--style-strength -1", "generate {city} -o {out}.gpkg --style-from {city} --style-strength -1"),
    ("--epochs 0", "train-bvae {city} -o {out}.pt --epochs 0"),
    ("train-bvae --batch 0", "train-bvae {city} -o {out}.pt --batch 0"),
    ("train-bvae --lr nan", "train-bvae {city} -o {out}.pt --lr nan"),
    ("train-bvae --levels 1", "train-bvae {city} -o {out}.pt --levels 1"),
    ("train-bvae --threads 0", "train-bvae {city} -o {out}.pt --threads 0"),
    ("train-bvae --dropout 1.5", "train-bvae {city} -o {out}.pt --dropout 1.5"),
    ("train-gmae --steps 0", "train-gmae {city} --bvae {bvae} -o {out}.pt --steps 0"),
    ("train-gmae --batch 0", "train-gmae {city} --bvae {bvae} -o {out}.pt --batch 0"),
    ("train-gmae --eval-every 0", "train-gmae {city} --bvae {bvae} -o {out}.pt --eval-every 0"),
    ("train-gmae --radius -1", "train-gmae {city} --bvae {bvae} -o {out}.pt --radius -1"),
    ("train-gmae --lr nan", "train-gmae {city} --bvae {bvae} -o {out}.pt --lr nan"),
    ("train-gmae --lr inf", "train-gmae {city} --bvae {bvae} -o {out}.pt --lr inf"),
    ("train-gmae --isolate 2", "train-gmae {city} --bvae {bvae} -o {out}.pt --isolate 2"),
    ("prepare --min-area nan", "prepare {roads} -o {out}.gpkg --min-area nan"),
    ("prepare --min-area over --max-area", "prepare {roads} -o {out}.gpkg --min-area 5000 --max-area 100"),
    ("prepare --bbox nan", "prepare {roads} -o {out}.gpkg --bbox=nan,0,1,1"),
    ("prepare --bbox out of range", "prepare {roads} -o {out}.gpkg --bbox=0,0,200,1"),
    ("prepare --road-classes empty", "prepare {roads} -o {out}.gpkg --road-classes=,"),
    ("codec-eval --rows 0", "codec-eval {city} --rows 0"),
    ("bvae-eval --refine-steps -1", "bvae-eval {city} --model {bvae} --refine-steps -1"),
    ("probe --low over --high", "probe {city} --labels {labels} --field income -o {out}.gpkg --low 0.9 --high 0.2"),
    ("plot --blocks 0", "plot {city} {layout} -o {out}.png --blocks 0"),
    ("an unknown option", "generate {city} -o {out}.gpkg --no-such-option"),
    ("an unknown command", "regenerate {city}"),
]


@pytest.mark.parametrize("name,template", BAD_OPTIONS, ids=[c[0] for c in BAD_OPTIONS])
def test_bad_option_values_get_one_error_line(files, name, template):
    out = files["folder"] / "fresh"
    assert_refused(_args(template, files, out), _inputs(files), [Path(f"{out}.gpkg"), Path(f"{out}.pt")])


@pytest.fixture(scope="module")
def large_city(tmp_path_factory):
    """A 29 x 29 block grid: long enough a run at T = 1000 to be interrupted in the middle."""
    folder = tmp_path_factory.mktemp("large")
    roads = write_layer(str(folder / "roads.gpkg"), grid_roads(n=30))
    city = folder / "grid.gpkg"
    result = run_cli("prepare", roads, "-o", city, "--quiet")
    assert result.returncode == 0, result.stderr
    return city


def _start_generate(city: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "engine", "generate", str(city), "-o", str(out),
                             "--prior-fraction", "0", "--steps", "1000", "--workers", "2"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_work(process: subprocess.Popen, seconds: float = 5.0) -> None:
    """Let the run get past its start-up (torch's import, the models) into the work."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.1)
    assert process.poll() is None, "the run ended before it could be interrupted"


@pytest.mark.parametrize("signum,status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_an_interrupted_run_leaves_nothing_and_says_so(large_city, tmp_path, signum, status):
    before = digest(str(large_city))
    out = tmp_path / "out.gpkg"
    process = _start_generate(large_city, out)
    _wait_for_work(process)
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=30)
    result = subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)
    assert_one_error_line(result, status, match="interrupted by " + signal.Signals(signum).name)
    assert not out.exists() and not temporaries(tmp_path)
    assert digest(str(large_city)) == before


def test_a_killed_writers_temporary_file_is_removed_by_the_next_run(large_city, tmp_path, files):
    """A SIGKILL leaves what it was writing; the next run to the same destination removes it once its
    writer is gone, and keeps a live writer's."""
    out = tmp_path / "out.gpkg"
    process = _start_generate(large_city, out)
    _wait_for_work(process)
    process.kill()
    process.communicate(timeout=30)
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(gone.stdout)
    stale = tmp_path / f".out.gpkg.coho-tmp-{dead_pid}-0badcafe.gpkg"
    live = tmp_path / f".out.gpkg.coho-tmp-{os.getpid()}-0000beef.gpkg"
    stale.write_bytes(b"left by a killed writer")
    live.write_bytes(b"being written by a live one")
    result = run_cli("generate", files["city"], "-o", out, "--prior-fraction", "0", "--steps", "2")
    assert result.returncode == 0, result.stderr
    assert out.exists() and not stale.exists() and live.exists()
    assert temporaries(tmp_path) == [live.name]


def test_a_signal_during_start_up_is_one_error_line(files, tmp_path):
    out = tmp_path / "map.png"
    process = subprocess.Popen([sys.executable, "-m", "engine", "plot", str(files["city"]), str(files["layout"]),
                                "-o", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)                                  # in the imports, before the command runs
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    if process.returncode == 0:
        pytest.skip("the run ended before the signal (a fast machine)")
    assert_one_error_line(subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr), 130,
                          match="interrupted by SIGINT")
    assert not out.exists() and not temporaries(tmp_path)


def test_inputs_that_would_count_twice_or_cannot_be_read(files, tmp_path):
    truncated = tmp_path / "city.osm.bz2"
    truncated.write_bytes(b"BZh9")
    assert_refused(["prepare", truncated, "-o", tmp_path / "x.gpkg"], [truncated], [tmp_path / "x.gpkg"],
                   match="bzip2")
    link = tmp_path / "again.gpkg"
    link.symlink_to(files["roads"])
    assert_refused(["prepare", files["roads"], link, "-o", tmp_path / "x.gpkg"], _inputs(files),
                   [tmp_path / "x.gpkg"], match="given twice")


def _edited_copy(source: Path, target: Path, sql: str) -> Path:
    from osgeo import ogr
    shutil.copy(source, target)
    data = ogr.Open(str(target), 1)
    data.ExecuteSQL(sql)              # through GDAL: the GeoPackage's triggers call its SQL functions
    data = None
    return target


def test_a_city_graph_with_impossible_values_is_refused(files, tmp_path):
    tall = _edited_copy(files["city"], tmp_path / "tall.gpkg", "UPDATE buildings SET height = 1e308")
    assert_refused(["generate", tall, "-o", tmp_path / "x.gpkg"], [tall], [tmp_path / "x.gpkg"], match="height")
    hollow = _edited_copy(files["city"], tmp_path / "hollow.gpkg", "DELETE FROM buildings")
    assert_refused(["codec-eval", hollow], [hollow], match="n_buildings")
    seven = _edited_copy(files["city"], tmp_path / "seven.gpkg", "UPDATE blocks SET known = 7")
    assert_refused(["generate", seven, "-o", tmp_path / "x.gpkg"], [seven], [tmp_path / "x.gpkg"], match="known")


def test_a_checkpoint_of_another_run_is_not_resumed(files, tmp_path):
    """A GMAE checkpoint of 2 steps on one city, resumed for another number of steps: refused, named."""
    model = tmp_path / "g.pt"
    result = run_cli("train-gmae", files["city"], "--bvae", files["bvae"], "-o", model, "--steps", "2",
                     "--batch", "2", "--eval-every", "1", "--quiet")
    assert result.returncode == 0, result.stderr
    checkpoint = Path(f"{model}.ckpt")
    assert checkpoint.exists()
    assert_refused(["train-gmae", files["city"], "--bvae", files["bvae"], "-o", model, "--steps", "3", "--batch", "2",
                    "--eval-every", "1", "--resume", "--quiet"], [checkpoint, model] + _inputs(files),
                   match="another training run")


def test_a_file_name_too_long_for_the_folder_is_refused_up_front(files, tmp_path):
    assert_refused(["generate", files["city"], "-o", tmp_path / ("x" * 250 + ".gpkg")], _inputs(files),
                   match="too long")


def test_a_vertex_outside_degrees_does_not_move_the_working_crs(tmp_path):
    """One vertex at 1e10 in a lon/lat layer spoilt the layer's extent: the whole file was refused."""
    from shapely.geometry import LineString
    lines = [LineString([(24.93 + 0.001 * i, 60.170), (24.93 + 0.001 * i, 60.175)]) for i in range(5)]
    lines += [LineString([(24.93, 60.170 + 0.001 * j), (24.934, 60.170 + 0.001 * j)]) for j in range(6)]
    lines.append(LineString([(24.93, 60.171), (1e10, 60.171)]))
    roads = write_layer(str(tmp_path / "roads.gpkg"), lines, epsg=4326)
    result = run_cli("prepare", roads, "-o", tmp_path / "city.gpkg", "--quiet")
    assert result.returncode == 0, result.stderr
    assert "EPSG:32635" in result.stdout, result.stdout
    blocks = [line for line in result.stdout.splitlines() if line.strip().startswith("blocks ")]
    assert int(blocks[0].split()[-1]) >= 12, result.stdout


def test_a_layout_with_an_impossible_height_is_not_scored(files, tmp_path):
    layout = _edited_copy(files["layout"], tmp_path / "layout.gpkg", "UPDATE buildings SET height = 1e308")
    assert_refused(["evaluate", "--real", files["city"], "--generated", layout], [layout, files["city"]],
                   match="height")


def test_a_block_cache_of_other_cities_is_not_used(files, tmp_path):
    other = tmp_path / "other.gpkg"
    result = run_cli("prepare", files["roads"], "--name", "elsewhere", "-o", other, "--quiet")
    assert result.returncode == 0, result.stderr
    cache = tmp_path / "blocks.npz"
    from engine.models.bvae_data import encode_graphs
    from engine.graph.graph_file import read_city_graph
    encode_graphs([read_city_graph(str(other))]).save(str(cache))
    assert_refused(["train-bvae", files["city"], "-o", tmp_path / "m.pt", "--dataset", cache, "--quiet"],
                   [cache] + _inputs(files), [tmp_path / "m.pt"], match="holds the blocks of elsewhere")
