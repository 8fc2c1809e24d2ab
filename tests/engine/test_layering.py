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
    process), nor use ``engine.common.forked``."""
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
            "for m in pkgutil.walk_packages(engine.__path__, 'engine.'):\n"
            "    if not m.name.endswith('__main__'): importlib.import_module(m.name)\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('qgis', 'PyQt5', 'PyQt6', 'PySide2')]\n"
            "print(bad); raise SystemExit(1 if bad else 0)\n")
    result = subprocess.run([sys.executable, "-c", code], cwd=ENGINE.parent, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_shipped_models_are_found_and_load():
    """The models `make train` committed are where the engine looks for them, and they load."""
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    assert gmae.config.dims == bvae.model.config.latent and gmae.config.levels == bvae.dimq.levels


#: the engine's stages in pipeline order (``engine/__init__.py``): a module imports only from its own stage
#: or an earlier one, so no two stages (and no two modules) import each other
STAGES = ("common", "reading", "graph", "footprints", "models", "training", "generation", "evaluation", "cli")
#: "about 400 lines" (issue 28), with a little room
MAX_MODULE_LINES = 420


def engine_imports(path: Path):
    """(line, imported engine module as a dotted name, whether at the module's top level) of every engine
    import in ``path``, inside functions too; ``from X import name`` counts module ``X.name`` where that is one."""
    tree = ast.parse(path.read_text(), filename=str(path))
    parts = list(path.relative_to(ENGINE.parent).with_suffix("").parts)
    package = parts if parts[-1] == "__init__" else parts[:-1]
    package = [p for p in package if p != "__init__"]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1] + ([node.module] if node.module else [])
            elif (node.module or "").split(".")[0] == "engine":
                base = node.module.split(".")
            else:
                continue
            for alias in node.names:
                module = ".".join(base + [alias.name])
                yield node.lineno, module if _is_module(module) else ".".join(base), node in tree.body


def _is_module(dotted: str) -> bool:
    path = ENGINE.parent.joinpath(*dotted.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def stage_of(dotted: str) -> str:
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in STAGES else "engine"


def test_the_engine_folders_are_its_stages():
    """Every module sits in one stage's folder (only the package's own ``__init__`` and ``__main__`` above)."""
    loose = sorted(p.name for p in ENGINE.glob("*.py") if p.name not in ("__init__.py", "__main__.py"))
    folders = sorted(p.name for p in ENGINE.iterdir() if p.is_dir() and p.name != "__pycache__")
    assert loose == [] and folders == sorted(STAGES)


def test_each_stage_imports_only_itself_and_earlier_stages():
    offenders = []
    for path in ENGINE.rglob("*.py"):
        own = stage_of(".".join(path.relative_to(ENGINE.parent).with_suffix("").parts))
        for line, module, _ in engine_imports(path):
            target = stage_of(module)
            if own in STAGES and target in STAGES and STAGES.index(target) > STAGES.index(own):
                offenders.append((str(path.relative_to(ENGINE.parent)), line, module))
    assert offenders == []


def test_no_import_cycle_between_modules():
    """Module-level imports form no cycle (imports inside functions are run later and may go either way
    within a stage)."""
    graph = {}
    for path in ENGINE.rglob("*.py"):
        parts = list(path.relative_to(ENGINE.parent).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        graph[name] = {m for _, m, top in engine_imports(path) if top and m != name}
    done, active = set(), []

    def visit(name):
        if name in active:
            raise AssertionError(f"import cycle: {' -> '.join(active[active.index(name):] + [name])}")
        if name in done:
            return
        active.append(name)
        for other in graph.get(name, ()):
            visit(other)
        active.pop()
        done.add(name)

    for name in graph:
        visit(name)


def test_no_engine_module_is_longer_than_about_400_lines():
    long = [(str(p.relative_to(ENGINE.parent)), n) for p in ENGINE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES]
    assert long == []


def test_generation_and_the_plugin_import_nothing_from_training():
    """Generation (adapting to a city included: ``generation.adapt`` fine-tunes with the batches and loss of
    ``models.gmae_batches``), the models, evaluation and the plugin never import a training module, at the
    top of a module or inside a function."""
    plugin = ENGINE.parent / "coho_qgis"
    paths = [p for stage in ("models", "generation", "evaluation") for p in (ENGINE / stage).rglob("*.py")]
    paths += [p for p in plugin.rglob("*.py") if p.relative_to(plugin).parts[0] != "engine"]   # not its link
    offenders = []
    for path in paths:
        text = path.read_text()
        for line, module, top in engine_imports(path) if path.is_relative_to(ENGINE) else plugin_imports(text):
            if stage_of(module) == "training":
                offenders.append((str(path.relative_to(ENGINE.parent)), line, module))
    assert offenders == []


def plugin_imports(text: str):
    """(line, engine module, top level) of the plugin's imports of the engine (``..engine.x.y``)."""
    tree = ast.parse(text)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "engine":
            for alias in node.names:
                module = f"{node.module}.{alias.name}"
                yield node.lineno, module if _is_module(module) else node.module, node in tree.body
