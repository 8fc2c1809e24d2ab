"""engine/ stays free of QGIS and Qt, and of pickle / eval / exec; the plugin never forks QGIS."""

import ast
import subprocess
import sys
from pathlib import Path

ENGINE = Path(__file__).resolve().parents[2] / "engine"
FORBIDDEN_MODULES = ("qgis", "PyQt5", "PyQt6", "PySide2", "PySide6", "sip", "pickle")


def imported_modules(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def test_engine_sources_import_no_qgis_or_qt():
    offenders = [(p.name, m) for p in ENGINE.rglob("*.py") for m in imported_modules(p)
                 if m.split(".")[0] in FORBIDDEN_MODULES]
    assert offenders == []


def test_engine_calls_no_eval_or_exec():
    offenders = []
    for path in ENGINE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("eval", "exec"):
                offenders.append((path.name, node.lineno))
    assert offenders == []


def test_the_plugin_asks_for_no_worker_processes():
    """QGIS's process holds Qt's threads: the plugin's calls into the engine never pass ``workers`` (one
    process), nor use ``engine.forked``."""
    plugin = ENGINE.parent / "coho_qgis"
    offenders = []
    for path in plugin.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and any(k.arg == "workers" for k in node.keywords):
                offenders.append((path.name, node.lineno))
            if isinstance(node, ast.ImportFrom) and node.module and node.module.endswith("forked"):
                offenders.append((path.name, node.lineno))
    assert offenders == []


def test_running_the_pipeline_loads_no_qt(tmp_path):
    """Importing every engine module (plots included) pulls in no Qt binding at run time."""
    code = ("import sys, pkgutil, importlib, engine\n"
            "for m in pkgutil.iter_modules(engine.__path__):\n"
            "    if m.name != '__main__': importlib.import_module('engine.' + m.name)\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('qgis', 'PyQt5', 'PyQt6', 'PySide2')]\n"
            "print(bad); raise SystemExit(1 if bad else 0)\n")
    result = subprocess.run([sys.executable, "-c", code], cwd=ENGINE.parent, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_shipped_models_are_found_and_load():
    """The models `make train` committed are where the engine looks for them, and they load."""
    from engine.resources import shipped_model
    from engine.bvae_model import load_model
    from engine.gmae_model import load_gmae
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    assert gmae.config.dims == bvae.model.config.latent and gmae.config.levels == bvae.dimq.levels


def modules_named(path: Path):
    """Every module ``path`` imports, at any level and inside functions too (relative ones by their name)."""
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            yield from (alias.name.split(".")[-1] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield (node.module or "").split(".")[-1]
            if node.module in (None, "engine"):                   # from . import x / from engine import x
                yield from (alias.name for alias in node.names)


#: the modules that generate a layout from trained models (issue 28: none of them imports training)
GENERATION = ("generate", "layout", "layout_run", "options", "bvae_model", "gmae_model", "gmae", "bvae",
              "decoded_heights", "height_calibration", "heights", "style", "area", "evaluate")


def test_generation_and_the_plugin_import_nothing_from_training():
    """Only adapting (``engine.adapt``, a fine-tuning, which the layout tools start where asked) reaches the
    training modules."""
    training = {"train_bvae", "train_gmae"}
    paths = [ENGINE / f"{name}.py" for name in GENERATION]
    plugin = ENGINE.parent / "coho_qgis"
    paths += [p for p in plugin.rglob("*.py") if p.relative_to(plugin).parts[0] != "engine"]   # not its link
    offenders = [(str(p.relative_to(ENGINE.parent)), m) for p in paths for m in modules_named(p) if m in training]
    assert offenders == []
