"""Issue 24 on the QGIS side: a completion a GIS analyst can trust.

The layout tools write the command line's schema (engine.generation.schema) with every kept building's height filled and
say what they kept; block size limits, the empty-block policy, open space and a blocks layer reach the
engine; Evaluate layout scores only the generated blocks; a style city can be a file made by Build city graph
or two layers; Fill missing heights keeps every input field; a file output opens styled by height (Shapefile
included); the model pair is checked; encoding the existing blocks can be cancelled. Real data: Helsinki
(and the Queens Village window), with the shipped models.
"""

import os
import re

import numpy as np
import pytest
from qgis.core import QgsProcessingFeedback, QgsVectorLayer


#: height_src of a layout's buildings (docs/outputs.md), and of Fill missing heights
LAYOUT_HEIGHT_SOURCES = {"tagged", "levels", "predicted", "nearby median", "city median", "block VAE", "default", "generated",
                         "calibrated", "typical height"}
#: how a kept building without a height gets one (``engine.generation.heights.fit_predict``)
FILLED = {"predicted", "nearby median", "city median"}


class Log(QgsProcessingFeedback):
    """Feedback that keeps the log's lines."""

    def __init__(self):
        super().__init__()
        self.lines = []

    def pushInfo(self, info):  # noqa: N802
        super().pushInfo(info)
        self.lines.append(info)


def run_tool(name, params, feedback=None):
    from qgis import processing
    return processing.run(name, params, feedback=feedback or Log())


def rows(path_or_layer):
    layer = path_or_layer if isinstance(path_or_layer, QgsVectorLayer) else QgsVectorLayer(path_or_layer, "l", "ogr")
    assert layer.isValid()
    names = layer.fields().names()
    return [dict(zip(names, f.attributes())) for f in layer.getFeatures()]


def null(value):
    return value is None or (hasattr(value, "isNull") and value.isNull())


@pytest.fixture(scope="module")
def provider(qgis_processing):
    from qgis.core import QgsApplication
    from coho_qgis.processing.provider import CohoProvider
    provider = CohoProvider()
    QgsApplication.processingRegistry().addProvider(provider)
    yield provider
    QgsApplication.processingRegistry().removeProvider(provider)


@pytest.fixture(scope="module")
def helsinki(helsinki_pbf):
    return {"ROADS": f"{helsinki_pbf}|layername=lines", "BUILDINGS": f"{helsinki_pbf}|layername=multipolygons"}


@pytest.fixture(scope="module")
def completed(provider, helsinki, tmp_path_factory):
    """Complete layout of Helsinki (shipped models) written to a Shapefile, and its log."""
    path = tmp_path_factory.mktemp("completed") / "completed.shp"
    log = Log()
    result = run_tool("coho:completelayout", {**helsinki, "OUTPUT": str(path)}, log)
    assert result["OUTPUT"].split("|")[0] == str(path)
    return str(path), log.lines


@pytest.fixture(scope="module")
def graph_files(provider, helsinki, tmp_path_factory):
    """Build city graph of Helsinki: its blocks and buildings as two tables of one GeoPackage, its city graph
    file, and the whole-file-is-blocks case made from the first."""
    folder = tmp_path_factory.mktemp("graph")
    tables, city = folder / "layers.gpkg", folder / "city.gpkg"
    result = run_tool("coho:buildcitygraph", {
        **helsinki, "EMPTY_BLOCKS": 1,                   # "known to be empty": every empty block known
        "OUTPUT_BLOCKS": f"ogr:dbname='{tables}' table=\"blocks\" (geom)",
        "OUTPUT_BUILDINGS": f"ogr:dbname='{tables}' table=\"buildings\" (geom)", "OUTPUT_GRAPH": str(city)})
    assert result["OUTPUT_GRAPH"] == str(city)
    from osgeo import gdal
    blocks_only = folder / "blocks_only.gpkg"
    gdal.VectorTranslate(str(blocks_only), str(tables), layers=["blocks"], format="GPKG")
    return {"tables": str(tables), "city": str(city), "blocks_only": str(blocks_only)}


def test_layout_tools_write_the_engine_schema_to_a_shapefile_that_opens_styled(completed):
    from qgis.core import QgsGraduatedSymbolRenderer
    from engine.generation import schema
    from qgis._3d import Qgs3D
    Qgs3D.initialize()                       # as QGIS does at start: the 3D renderers a style can name
    path, log = completed
    layer = QgsVectorLayer(path, "completed", "ogr")          # opened afresh: its .qml is its default style
    names = [name for name, _ in schema.BUILDING_FIELDS]
    assert layer.fields().names()[:len(names)] == names                # (input attributes may follow)
    assert all(len(name) <= 10 for name in names)
    for name, kind in schema.BUILDING_FIELDS:
        if kind == "str":
            assert layer.fields().field(name).length() == schema.STRING_WIDTH, name
    assert os.path.exists(path[:-4] + ".qml")
    assert isinstance(layer.renderer(), QgsGraduatedSymbolRenderer) and '"height"' in layer.renderer().classAttribute()
    assert layer.renderer3D() is not None
    # the input attributes under names COHO chose (no GDAL truncation), each renamed one with its input name
    # as alias, and the log names them
    assert all(len(name) <= 10 for name in layer.fields().names())
    fields = layer.fields()
    aliases = {fields.at(i).name(): layer.attributeAlias(i) for i in range(fields.count()) if layer.attributeAlias(i)}
    assert aliases.get("addr_house") == "addr:housenumber" and aliases.get("addr_hou_2") == "addr:housename"
    assert any("Shapefile field names are at most 10 characters: " in line
               and "addr:housenumber -> addr_house" in line for line in log)
    table = rows(layer)
    sources = [r["source"] for r in table]
    kept = [r for r in table if r["source"] in ("prior", "unassigned")]
    assert sources.count("prior") > 300 and sources.count("unassigned") >= 1
    assert set(sources) <= {"prior", "unassigned", "generated"}
    # every kept building's height is filled, and says how
    assert not any(null(r["height"]) for r in table)
    assert {r["height_src"] for r in kept} <= LAYOUT_HEIGHT_SOURCES - {"generated", "calibrated", "typical height"}
    # Helsinki's kept buildings have enough real heights: every generated height is calibrated to them
    made = [r for r in table if r["source"] == "generated"]
    assert made and {r["height_src"] for r in made} == {"calibrated"}
    assert f"{len(made)} generated buildings: heights set from the known heights around them" in "\n".join(log)
    predicted = sum(r["height_src"] in FILLED for r in kept)
    assert predicted > 100
    assert all(r["source_id"] and r["confidence"] == 1.0 and r["step"] == 0 for r in kept)
    assert all(null(r["source_id"]) or r["source_id"] == "" for r in table if r["source"] == "generated")
    # the log says how many were kept, generated and predicted
    text = "\n".join(log)
    assert f"Kept {len(kept)} input buildings ({sources.count('prior')} prior" in text
    assert f"{sources.count('unassigned')} unassigned" in text
    assert f"{sources.count('generated')} buildings generated in" in text
    assert f"{predicted} kept buildings without a height got one" in text


def test_the_layout_parameters_are_the_engines():
    from coho_qgis.processing import layout_tool
    from coho_qgis.processing.complete_layout import CompleteLayout
    from coho_qgis.processing.fill_heights import FillMissingHeights
    from coho_qgis.processing.generate_layout import GenerateLayout
    from engine.graph.assign import KNOWN_POLICIES
    from engine.graph.blocks import BlockOptions
    assert not hasattr(layout_tool, "BUILDING_FIELDS")         # one schema: engine.generation.schema's
    for algorithm in (CompleteLayout(), GenerateLayout(), FillMissingHeights()):
        algorithm.initAlgorithm()
        assert algorithm.parameterDefinition("MIN_AREA").defaultValue() == BlockOptions().min_area_m2
        assert algorithm.parameterDefinition("MAX_AREA").defaultValue() == BlockOptions().max_area_m2
        assert len(algorithm.parameterDefinition("EMPTY_BLOCKS").options()) == len(KNOWN_POLICIES)
        blocks = algorithm.parameterDefinition("BLOCKS")
        assert blocks is not None and blocks.flags() & blocks.FlagOptional
        if not isinstance(algorithm, FillMissingHeights):
            assert algorithm.parameterDefinition("FILL_OPEN_SPACE").defaultValue() is False
            assert algorithm.parameterDefinition("FILL_HEIGHTS").defaultValue() is True
            assert "Predict missing heights of kept buildings" == algorithm.parameterDefinition(
                "FILL_HEIGHTS").description()


def test_block_limits_open_space_and_no_height_fill_reach_the_engine(provider, helsinki, completed):
    log = Log()
    layer = run_tool("coho:completelayout", {**helsinki, "MAX_AREA": 20000.0, "FILL_OPEN_SPACE": True,
                                             "FILL_HEIGHTS": False, "CALIBRATE_HEIGHTS": False, "OUTPUT": "memory:"},
                     log)["OUTPUT"]
    table, default = rows(layer), rows(completed[0])
    assert {r["height_src"] for r in table if r["source"] == "generated"} == {"generated"}   # the block VAE's
    unassigned = sum(r["source"] == "unassigned" for r in table)
    assert unassigned > sum(r["source"] == "unassigned" for r in default)   # larger faces are no block
    assert any(null(r["height"]) and r["height_src"] == "missing" for r in table)
    assert not any("without a height got one" in line for line in log.lines)
    assert any("Missing heights of kept buildings not predicted" in line for line in log.lines)
    # open space: left empty (and said) by default, filled when asked
    assert any("open-space block" in line and "left empty" in line for line in completed[1])
    assert not any("open-space block" in line for line in log.lines)
    with pytest.raises(Exception, match="must be larger than the smallest"):
        run_tool("coho:completelayout", {**helsinki, "MIN_AREA": 5000.0, "MAX_AREA": 4000.0, "OUTPUT": "memory:"})


def test_generate_on_a_blocks_layer_and_the_empty_block_policy(provider, graph_files):
    blocks = QgsVectorLayer(f"{graph_files['tables']}|layername=blocks", "blocks", "ogr")
    assert blocks.isValid() and blocks.featureCount() > 30
    assert {f["known"] for f in blocks.getFeatures()} == {1}        # EMPTY_BLOCKS "known to be empty"
    # a table of a GeoPackage gets its style in the file's layer_styles, not a .qml that would style them all
    from qgis.core import QgsGraduatedSymbolRenderer
    buildings = QgsVectorLayer(f"{graph_files['tables']}|layername=buildings", "buildings", "ogr")
    assert isinstance(buildings.renderer(), QgsGraduatedSymbolRenderer)
    assert blocks.renderer().type() == "singleSymbol" and not os.path.exists(graph_files["tables"][:-5] + ".qml")
    layer = run_tool("coho:generatelayout", {"BLOCKS": f"{graph_files['tables']}|layername=blocks", "STEPS": 2,
                                             "OUTPUT": "memory:"})["OUTPUT"]
    table = rows(layer)
    assert table and {r["source"] for r in table} == {"generated"}
    assert max(r["block_id"] for r in table) < blocks.featureCount()
    assert layer.crs() == blocks.crs()


def test_a_style_city_from_build_city_graph_or_from_layers(provider, helsinki, graph_files):
    common = {"ROADS": helsinki["ROADS"], "STEPS": 1, "STYLE_STRENGTH": 2, "SEED": 3, "OUTPUT": "memory:"}
    outputs = {}
    for key, style in (("file", {"STYLE_CITY": graph_files["city"]}),
                       ("tables", {"STYLE_CITY": graph_files["tables"]}),
                       ("layers", {"STYLE_ROADS": helsinki["ROADS"], "STYLE_BUILDINGS": helsinki["BUILDINGS"]})):
        log = Log()
        outputs[key] = rows(run_tool("coho:generatewithstyle", {**common, **style}, log)["OUTPUT"])
        assert outputs[key] and {r["source"] for r in outputs[key]} == {"generated"}, key
        if key == "tables":
            assert any("Style city from Build city graph's layers" in line for line in log.lines)
    # Build city graph's city graph file holds the graph the layers make: the same style, the same layout
    assert [(r["block_id"], r["height"]) for r in outputs["file"]] == \
        [(r["block_id"], r["height"]) for r in outputs["layers"]]
    from qgis.core import QgsProcessingException
    for style, message in (({"STYLE_ROADS": helsinki["ROADS"]}, "needs both its roads"),
                           ({}, "Give a style city"),
                           ({"STYLE_CITY": graph_files["city"], "STYLE_ROADS": helsinki["ROADS"],
                             "STYLE_BUILDINGS": helsinki["BUILDINGS"]}, "not both"),
                           ({"STYLE_CITY": graph_files["blocks_only"]}, "'Blocks' layer but not its 'Buildings")):
        with pytest.raises(QgsProcessingException, match=message):
            run_tool("coho:generatewithstyle", {**common, **style})


def test_evaluate_layout_scores_only_the_generated_blocks(provider, helsinki, completed, tmp_path):
    path = completed[0]
    table = rows(path)
    kept_blocks = {r["block_id"] for r in table if r["source"] == "prior"}
    report = tmp_path / "report.html"
    result = run_tool("coho:evaluatelayout", {**helsinki, "GENERATED": path, "REPORT": str(report)})
    assert result["N_BLOCKS_KEPT"] == len(kept_blocks)
    everything = run_tool("coho:evaluatelayout", {**helsinki, "GENERATED": helsinki["BUILDINGS"],
                                                  "REPORT": str(tmp_path / "all.html")})
    # the real buildings have no 'source' field: every known block is scored, as before
    assert everything["N_BLOCKS_KEPT"] == 0 and everything["N_BLOCKS_SCORED"] > 30
    assert 0 < result["N_BLOCKS_SCORED"] <= everything["N_BLOCKS_SCORED"] - len(kept_blocks)
    text = report.read_text()
    scope = re.search(r"<p id='scored-blocks'>(.*?)</p>", text).group(1)
    assert f"the {int(result['N_BLOCKS_SCORED'])} generated blocks" in scope
    assert f"{len(kept_blocks)} blocks holding kept buildings" in scope


def test_evaluate_layouts_open_space_rule_is_the_engines(helsinki_graph):
    from coho_qgis.processing.evaluate_layout import open_space_blocks
    from engine.graph.assign import open_space_blocks as engine_rule
    assert open_space_blocks(helsinki_graph) == np.flatnonzero(engine_rule(helsinki_graph)).tolist()


def test_fill_missing_heights_keeps_every_input_field_and_opens_styled(provider, helsinki, helsinki_pbf, tmp_path):
    from qgis.core import QgsGraduatedSymbolRenderer
    out = tmp_path / "heights.gpkg"
    log = Log()
    result = run_tool("coho:fillmissingheights", {**helsinki, "OUTPUT": str(out)}, log)
    source = QgsVectorLayer(helsinki["BUILDINGS"], "in", "ogr")
    layer = QgsVectorLayer(result["OUTPUT"], "out", "ogr")
    inputs = [n for n in source.fields().names()]
    assert [n for n in layer.fields().names() if n != "fid"] == inputs + ["height", "height_src"]
    table = rows(layer)
    buildings = [f for f in source.getFeatures() if not null(f["building"]) and f["building"] != "no"]
    assert len(table) > 0.95 * len(buildings) and len(table) <= len(buildings)
    by_id = {(r["osm_id"], r["osm_way_id"]): r for r in table}
    assert len(by_id) == len(table)
    words = {r["height_src"] for r in table}
    assert words <= (LAYOUT_HEIGHT_SOURCES - {"generated", "calibrated", "typical height"}) | {"missing"} and words & FILLED
    assert all(not null(r["height"]) and r["height"] > 0 for r in table if r["height_src"] != "missing")
    assert sum(r["height_src"] == "missing" for r in table) < 0.05 * len(table)
    # tagged heights are the input's own
    for r in table:
        if r["height_src"] == "tagged":
            tag = re.search(r'"(?:building:)?height"=>"([0-9.]+)', r["other_tags"] or "")
            assert tag and float(tag.group(1)) == pytest.approx(r["height"]), r
    assert os.path.exists(tmp_path / "heights.qml")
    assert isinstance(layer.renderer(), QgsGraduatedSymbolRenderer)
    # to a Shapefile: the long input names renamed on purpose, their input names as aliases
    shp = QgsVectorLayer(run_tool("coho:fillmissingheights", {**helsinki, "OUTPUT": str(tmp_path / "heights.shp")})
                         ["OUTPUT"], "shp", "ogr")
    assert "admin_leve" in shp.fields().names() and all(len(n) <= 10 for n in shp.fields().names())
    assert shp.attributeAlias(shp.fields().indexOf("admin_leve")) == "admin_level"
    assert any("buildings written; height_src:" in line for line in log.lines)


def test_a_gmae_of_another_block_vae_is_refused(provider, helsinki_pbf, tiny_models):
    from qgis.core import QgsProcessingException
    with pytest.raises(QgsProcessingException, match="another block VAE"):
        run_tool("coho:completelayout", {"ROADS": f"{helsinki_pbf}|layername=lines",
                                         "BVAE_MODEL": str(tiny_models[4] / "bvae.pt"), "OUTPUT": "memory:"})


def test_city_codes_report_progress_can_be_cancelled_and_are_the_same(queens_window_graph):
    """Encoding a city's blocks (``city_codes``, the first stage of completion: about 10 s on Queens)
    reports its progress often enough to stop within a second, and gives the same codes."""
    import time
    from engine.common.progress import Cancelled
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import city_codes
    bvae = load_model(shipped_model("bvae.pt"))
    graph = queens_window_graph
    plain = city_codes(graph, bvae)
    calls, stamps = [], [time.perf_counter()]

    def progress(fraction, message):
        calls.append((fraction, message))
        stamps.append(time.perf_counter())
    watched = city_codes(graph, bvae, progress=progress)
    assert np.array_equal(plain.q, watched.q) and np.array_equal(plain.has_code, watched.has_code)
    fractions = [f for f, _ in calls]
    assert len(calls) >= 5 and fractions == sorted(fractions) and fractions[-1] == 1.0
    assert max(np.diff(stamps)) < 1.0
    seen = []

    def stop(fraction, message):
        seen.append(message)
        if len(seen) == 3:
            raise Cancelled()
    with pytest.raises(Cancelled):
        city_codes(graph, bvae, progress=stop)
    assert len(seen) == 3


def test_completion_reports_its_encoding_stage(helsinki_graph):
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    bvae = load_model(shipped_model("bvae.pt"))
    gmae = load_gmae(shipped_model("gmae.pt"), bvae=bvae)
    messages = []
    complete_city(helsinki_graph, bvae, gmae, GenerationOptions(steps=2), progress=lambda f, m: messages.append((f, m)))
    encoding = [f for f, m in messages if m == "encoding blocks"]
    first_step = next(k for k, (_, m) in enumerate(messages) if m.startswith("generation step"))
    assert len(encoding) >= 3 and all(f <= 0.1 for f in encoding)     # 16 blocks a piece, then the batch
    assert max(k for k, (_, m) in enumerate(messages) if m == "encoding blocks") < first_step


@pytest.fixture(scope="module")
def heightless_helsinki(helsinki, helsinki_pbf, tmp_path_factory):
    """Helsinki's roads and its buildings without any height or levels (only their ids and building tag)."""
    from osgeo import gdal
    path = str(tmp_path_factory.mktemp("heightless") / "buildings.gpkg")
    gdal.VectorTranslate(path, helsinki_pbf, format="GPKG", layerName="buildings",
                         SQLStatement="SELECT osm_id, osm_way_id, building FROM multipolygons WHERE building IS NOT NULL")
    return {"ROADS": helsinki["ROADS"], "BUILDINGS": path}


def test_a_city_without_any_height_gets_the_block_vae_reading(provider, heightless_helsinki, tmp_path):
    log = Log()
    filled = rows(run_tool("coho:fillmissingheights", {**heightless_helsinki, "OUTPUT": str(tmp_path / "h.gpkg")},
                           log)["OUTPUT"])
    read = [r for r in filled if r["height_src"] != "missing"]        # missing: no usable polygon
    assert len(read) > 0.95 * len(filled) and {r["height_src"] for r in read} == {"block VAE"}
    assert len({round(r["height"], 1) for r in read}) > 20 and min(r["height"] for r in read) >= 2.0
    assert any("block VAE reads them" in line for line in log.lines)
    log = Log()
    completed = rows(run_tool("coho:completelayout", {**heightless_helsinki, "OUTPUT": str(tmp_path / "c.gpkg")},
                              log)["OUTPUT"])
    kept = [r for r in completed if r["source"] != "generated"]
    assert kept and {r["height_src"] for r in kept} == {"block VAE"}
    assert all(r["height"] >= 2.0 for r in completed)
    assert any("the block VAE read each of them" in line for line in log.lines)
