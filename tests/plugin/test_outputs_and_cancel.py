"""Issue 23 on the QGIS side: no output overwrites an input; a cancelled run stops between two pieces of
work and writes nothing; the engine's progress callback changes no building."""

import os

import numpy as np
import pytest
from qgis.core import QgsProcessingContext, QgsProcessingException, QgsProcessingFeedback, QgsVectorLayer

from tests.conftest import digest


def run_tool(name, params):
    from qgis import processing
    return processing.run(name, params)


@pytest.fixture()
def roads_gpkg(tmp_path, helsinki_pbf):
    """A GeoPackage holding Helsinki's roads (layer ``roads``), as a user's own data would be."""
    from osgeo import gdal
    path = tmp_path / "city.gpkg"
    gdal.VectorTranslate(str(path), helsinki_pbf, layers=["lines"], layerName="roads", format="GPKG")
    return path


def test_an_output_naming_an_input_file_is_refused_and_the_input_is_unchanged(coho_provider, roads_gpkg, tmp_path):
    before = digest(roads_gpkg)
    roads = f"{roads_gpkg}|layername=roads"
    link = tmp_path / "link.gpkg"
    link.symlink_to(roads_gpkg)
    layer = QgsVectorLayer(roads, "roads", "ogr")
    assert layer.isValid() and layer.featureCount() > 100
    count = layer.featureCount()
    for params in ({"ROADS": roads, "OUTPUT_BLOCKS": str(roads_gpkg)},           # the very file
                   {"ROADS": layer, "OUTPUT_BLOCKS": "memory:", "OUTPUT_EDGES": str(link)},   # a link to it
                   {"ROADS": roads, "OUTPUT_BLOCKS": f"ogr:dbname='{roads_gpkg}' table=\"blocks\" (geom)"}):
        with pytest.raises(QgsProcessingException, match="is the file of the input 'Roads"):
            run_tool("coho:buildcitygraph", params)
    # the path QGIS's tasks take (the dock's): prepareAlgorithm refuses before processAlgorithm
    from qgis.core import QgsApplication
    algorithm = QgsApplication.processingRegistry().createAlgorithmById("coho:buildcitygraph")
    feedback = QgsProcessingFeedback()
    results, ok = algorithm.run({"ROADS": roads, "OUTPUT_BLOCKS": str(roads_gpkg)}, QgsProcessingContext(), feedback)
    assert not ok and not results
    del algorithm          # an algorithm the registry made is Python's: gone before QGIS exits (else a segfault)
    assert digest(roads_gpkg) == before
    assert QgsVectorLayer(roads, "again", "ogr").featureCount() == count
    del layer, feedback    # Python's QGIS objects gone before QGIS exits


def test_outputs_over_model_files_reports_or_each_other_are_refused(coho_provider, roads_gpkg, tmp_path):
    from engine.common.resources import shipped_model
    roads = f"{roads_gpkg}|layername=roads"
    model = tmp_path / "gmae.pt"
    model.write_bytes(b"a model file")
    shipped = shipped_model("gmae.pt")
    shipped_before = digest(shipped)
    with pytest.raises(QgsProcessingException, match="is the file of the input 'GMAE model"):
        run_tool("coho:generatelayout", {"ROADS": roads, "GMAE_MODEL": str(model), "OUTPUT": str(model)})
    with pytest.raises(QgsProcessingException, match=r"is the file of the input 'GMAE model \(shipped\)'"):
        run_tool("coho:completelayout", {"ROADS": roads, "OUTPUT": shipped})
    with pytest.raises(QgsProcessingException, match="The output 'Report' .* is the file of the input 'Roads"):
        run_tool("coho:evaluatelayout", {"ROADS": roads, "BUILDINGS": roads, "GENERATED": roads,
                                         "REPORT": str(roads_gpkg)})
    both = str(tmp_path / "graph.gpkg")
    with pytest.raises(QgsProcessingException, match="name the same file"):
        run_tool("coho:buildcitygraph", {"ROADS": roads, "OUTPUT_BLOCKS": both, "OUTPUT_EDGES": both})
    assert model.read_bytes() == b"a model file" and digest(shipped) == shipped_before
    assert not os.path.exists(both)
    # layers of one GeoPackage, each by its table, are fine
    tables = {key: f"ogr:dbname='{both}' table=\"{key.lower()}\" (geom)" for key in ("OUTPUT_BLOCKS", "OUTPUT_EDGES")}
    result = run_tool("coho:buildcitygraph", {"ROADS": roads, **tables})
    assert QgsVectorLayer(result["OUTPUT_EDGES"], "edges", "ogr").featureCount() > 30


def test_a_cancelled_run_raises_and_writes_nothing(coho_provider, roads_gpkg, tmp_path):
    """Cancelled during the generation steps (the feedback's own text says when): a QgsProcessingException,
    so processing.run and qgis_process report a failure, and no output file."""
    from coho_qgis.processing.generate_layout import GenerateLayout

    class Cancelling(QgsProcessingFeedback):
        def setProgressText(self, text):  # noqa: N802
            super().setProgressText(text)
            if text.startswith("generation step 2"):
                self.cancel()

    out = tmp_path / "out.gpkg"
    algorithm = GenerateLayout()
    algorithm.initAlgorithm()
    feedback = Cancelling()
    context = QgsProcessingContext()
    params = {"ROADS": f"{roads_gpkg}|layername=roads", "OUTPUT": str(out)}
    assert algorithm.prepareAlgorithm(params, context, feedback)
    with pytest.raises(QgsProcessingException, match="Cancelled: nothing was written"):
        algorithm.processAlgorithm(params, context, feedback)
    assert feedback.isCanceled() and not out.exists()
    # cancelled while writing: the part already written is removed (``qgis_io.Outputs``)
    class CancelWhileWriting(QgsProcessingFeedback):
        def setProgressText(self, text):  # noqa: N802
            super().setProgressText(text)
            if text == "writing":
                self.cancel()

    with pytest.raises(QgsProcessingException, match="Cancelled: nothing was written"):
        algorithm.processAlgorithm(params, context, CancelWhileWriting())
    assert not out.exists() and not any(p.name.startswith("out.gpkg") for p in tmp_path.iterdir())


def test_the_progress_callback_changes_no_building_and_stops_the_work(helsinki_graph):
    from engine.models.bvae_model import DECODE_BATCH
    from engine.generation.layout import complete_city
    from engine.generation.options import GenerationOptions
    from engine.common.progress import Cancelled
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    for keep in (True, False):
        calls = []
        plain = complete_city(helsinki_graph, bvae, gmae, GenerationOptions(keep_existing=keep, seed=5))
        watched = complete_city(helsinki_graph, bvae, gmae, GenerationOptions(keep_existing=keep, seed=5),
                                progress=lambda f, m: calls.append((f, m)))
        assert len(plain.footprints) > 100 and watched.block == plain.block and watched.source == plain.source
        assert np.array_equal(watched.height, plain.height, equal_nan=True) and watched.step == plain.step
        assert all(watched.footprints.wkb(i) == plain.footprints.wkb(i) for i in range(len(plain.footprints)))
        fractions = [f for f, _ in calls]
        assert fractions[0] == 0.0 and fractions[-1] == 1.0 and fractions == sorted(fractions)
        texts = {m for _, m in calls}
        assert {"generation step 1 of 12", "generation step 12 of 12", "decoding blocks"} <= texts
        # a report after each decoding batch and after each generated block's footprints: a callback can
        # stop decoding between two blocks
        batches = -(-len(plain.generated_blocks) // DECODE_BATCH)
        assert sum(m == "decoding blocks" for _, m in calls) == len(plain.generated_blocks) + batches
    for stage, nth in (("generation step 3", 1), ("decoding blocks", 1), ("decoding blocks", 5)):
        seen = []

        def stop(fraction, message, stage=stage, nth=nth):
            seen.append(message)
            if sum(m.startswith(stage) for m in seen) == nth:
                raise Cancelled()
        with pytest.raises(Cancelled):
            complete_city(helsinki_graph, bvae, gmae, GenerationOptions(keep_existing=False), progress=stop)
        assert sum(m.startswith(stage) for m in seen) == nth and seen[-1].startswith(stage)   # no call after
