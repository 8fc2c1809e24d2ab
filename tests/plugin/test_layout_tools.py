"""Processing: coho:completelayout and coho:generatelayout on real OSM layers, with small trained models."""

import pytest
from qgis.core import QgsProcessingException

from tests.plugin.test_build_city_graph import osm_layer


def run_tool(name, params):
    from qgis import processing
    return processing.run(name, params)


def test_complete_layout_keeps_existing_and_generates_the_rest(coho_provider, helsinki_pbf, tiny_models):
    folder = tiny_models[4]
    roads, polygons = osm_layer(helsinki_pbf, "lines"), osm_layer(helsinki_pbf, "multipolygons")
    result = run_tool("coho:completelayout", {
        "ROADS": roads, "BUILDINGS": polygons, "BVAE_MODEL": str(folder / "bvae.pt"),
        "GMAE_MODEL": str(folder / "gmae.pt"), "STEPS": 4, "OUTPUT": "memory:"})
    layer = result["OUTPUT"]
    assert layer.crs().authid() == "EPSG:4326"
    from engine.generation.schema import BUILDING_FIELDS
    assert layer.fields().names()[:len(BUILDING_FIELDS)] == [name for name, _ in BUILDING_FIELDS]
    sources = [f["source"] for f in layer.getFeatures()]
    assert sources.count("prior") > 300                         # Helsinki's mapped buildings are kept
    steps = [f["step"] for f in layer.getFeatures() if f["source"] == "generated"]
    assert all(1 <= s <= 4 for s in steps)


def test_generate_layout_from_roads_alone(coho_provider, helsinki_pbf, tiny_models):
    folder = tiny_models[4]
    result = run_tool("coho:generatelayout", {
        "ROADS": osm_layer(helsinki_pbf, "lines"), "BVAE_MODEL": str(folder / "bvae.pt"),
        "GMAE_MODEL": str(folder / "gmae.pt"), "STEPS": 3, "OUTPUT": "memory:"})
    sources = {f["source"] for f in result["OUTPUT"].getFeatures()}
    assert sources <= {"generated"}
    # a typical height: every generated building's height_src says so, and their median is it
    typical = run_tool("coho:generatelayout", {
        "ROADS": osm_layer(helsinki_pbf, "lines"), "BVAE_MODEL": str(folder / "bvae.pt"),
        "GMAE_MODEL": str(folder / "gmae.pt"), "STEPS": 3, "TYPICAL_HEIGHT": 24.0, "OUTPUT": "memory:"})["OUTPUT"]
    import statistics
    assert {f["height_src"] for f in typical.getFeatures()} == {"typical height"}
    assert statistics.median(f["height"] for f in typical.getFeatures()) == pytest.approx(24.0, rel=1e-3)
    # an explicit code source (advanced parameter: 2 = bins, COHO's drawn bins) also writes a complete layer
    pooled = run_tool("coho:generatelayout", {
        "ROADS": osm_layer(helsinki_pbf, "lines"), "BVAE_MODEL": str(folder / "bvae.pt"),
        "GMAE_MODEL": str(folder / "gmae.pt"), "STEPS": 3, "CODES": 2, "OUTPUT": "memory:"})["OUTPUT"]
    assert pooled.featureCount() > 0
    assert all(f["source"] == "generated" and 1 <= f["step"] <= 3 for f in pooled.getFeatures())


def test_a_corrupt_model_file_is_refused(coho_provider, helsinki_pbf, tmp_path):
    junk = tmp_path / "bvae.pt"
    junk.write_bytes(b"this is not a model")
    # a layer source as a URI, not a layer object: a layer held by the exception's traceback outlives QGIS
    # at exit and crashes the interpreter there
    roads = f"{helsinki_pbf}|layername=lines"
    with pytest.raises(QgsProcessingException, match="not a readable model"):
        run_tool("coho:completelayout", {"ROADS": roads, "BVAE_MODEL": str(junk), "GMAE_MODEL": str(junk),
                                         "OUTPUT": "memory:"})


def test_evaluate_layout_scores_the_real_buildings_as_perfect(coho_provider, helsinki_pbf, tmp_path):
    polygons = osm_layer(helsinki_pbf, "multipolygons")
    report = tmp_path / "report.html"
    result = run_tool("coho:evaluatelayout", {"ROADS": osm_layer(helsinki_pbf, "lines"), "BUILDINGS": polygons,
                                              "GENERATED": polygons, "REPORT": str(report)})
    assert result["CTS"] == pytest.approx(0.0, abs=1e-9) and result["WD_CO"] == 0.0
    text = report.read_text()
    assert result["N_BLOCKS_SCORED"] > 30 and "cts" in text
    import base64
    figure = text.split("data:image/png;base64,")[1].split("'")[0]
    assert base64.b64decode(figure)[:8] == b"\x89PNG\r\n\x1a\n" and len(figure) > 20000


def test_socio_probe_tool_on_queens_tracts(coho_provider, tiny_models, queens_pbf):
    from tests.conftest import raw_file
    folder = tiny_models[4]
    tracts = raw_file("socio/nycgeo/queens_tracts2010_acs2013_2017.geojson")
    result = run_tool("coho:socioprobe", {
        "ROADS": f"{queens_pbf}|layername=lines", "BUILDINGS": f"{queens_pbf}|layername=multipolygons",
        "LABELS": tracts, "FIELD": "med_hhinc_est", "BVAE_MODEL": str(folder / "bvae.pt"),
        "GMAE_MODEL": str(folder / "gmae.pt"), "OUTPUT": "memory:"})
    layer = result["OUTPUT"]
    assert {"p_disadvantaged", "predicted", "label", "fold"} <= set(layer.fields().names())
    assert 0.0 <= result["GMAE_BALANCED_ACCURACY"] <= 1.0
    scored = [f["p_disadvantaged"] for f in layer.getFeatures() if f["p_disadvantaged"] not in (None,)]
    assert len(scored) > 300


def test_generate_layout_with_a_style_city(coho_provider, helsinki_pbf, tiny_models, tmp_path, helsinki_graph):
    from engine.graph.graph_file import write_city_graph
    folder = tiny_models[4]
    style_city = tmp_path / "style.gpkg"
    write_city_graph(helsinki_graph, str(style_city))
    for tool in ("coho:generatelayout", "coho:generatewithstyle"):
        result = run_tool(tool, {
            "ROADS": f"{helsinki_pbf}|layername=lines", "BVAE_MODEL": str(folder / "bvae.pt"),
            "GMAE_MODEL": str(folder / "gmae.pt"), "STEPS": 2, "STYLE_CITY": str(style_city), "STYLE_STRENGTH": 2,
            "OUTPUT": "memory:"})
        blocks = {f["block_id"] for f in result["OUTPUT"].getFeatures()}
        assert blocks and max(blocks) < helsinki_graph.n_blocks          # no super node in the output
    # Generate with style needs its style city
    with pytest.raises(QgsProcessingException, match="STYLE_CITY"):
        run_tool("coho:generatewithstyle", {"ROADS": f"{helsinki_pbf}|layername=lines", "OUTPUT": "memory:"})


def test_the_tools_defaults_are_the_engines_and_each_parameter_reaches_the_options(coho_provider):
    """Issue 28: one options object; a tool left at its defaults runs the engine's default options, and a
    parameter the user changes reaches them (the Processing tools' one binding)."""
    from qgis.core import QgsApplication, QgsProcessingContext
    from coho_qgis.engine.generation.options import GenerationOptions      # the plugin's copy of the engine
    context = QgsProcessingContext()
    for tool, fixed in (("coho:completelayout", {}), ("coho:generatelayout", {"keep_existing": False}),
                        ("coho:regeneratearea", {"variants": 3})):
        algorithm = QgsApplication.processingRegistry().createAlgorithmById(tool)
        defaults = {d.name(): d.defaultValue() for d in algorithm.parameterDefinitions()}
        assert algorithm.generation_options(defaults, context, **fixed) == GenerationOptions(**fixed), tool
        changed = {**defaults, "STEPS": 5, "SCHEDULE": 2, "SEED": 7, "METHOD": 2, "CODES": 2, "TIDY": False,
                   "CALIBRATE_HEIGHTS": False, "FILL_HEIGHTS": False}
        assert algorithm.generation_options(changed, context, **fixed) == GenerationOptions(
            steps=5, schedule="log", seed=7, method="copy", codes_from="bins", tidy=False, calibrate_heights=False,
            fill_kept_heights=False, **fixed), tool
        assert algorithm.generation_options({**defaults, "TYPICAL_HEIGHT": 18.5}, context, **fixed) == \
            GenerationOptions(typical_height=18.5, **fixed), tool
        with pytest.raises(QgsProcessingException, match="typical height must be from 2 to 150 m"):
            algorithm.generation_options({**defaults, "TYPICAL_HEIGHT": 1.0}, context, **fixed)
    complete = QgsApplication.processingRegistry().createAlgorithmById("coho:completelayout")
    defaults = {d.name(): d.defaultValue() for d in complete.parameterDefinitions()}
    assert complete.generation_options({**defaults, "ADAPT": True, "FILL_OPEN_SPACE": True}, context) == \
        GenerationOptions(adapt=True, fill_open_space=True)
