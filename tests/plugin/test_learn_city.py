"""Issue 26 in QGIS: *Learn from this city* writes an adapted GMAE that Complete layout takes, Complete layout
adapts first when asked, a cancel between training steps writes nothing, and the output never replaces an
input (the shipped model included). Real data: Helsinki, with the shipped models."""

import hashlib
from pathlib import Path

import pytest
from qgis.core import QgsProcessingContext, QgsProcessingException, QgsProcessingFeedback

from tests.plugin.test_trusted_layouts import Log, helsinki, provider, rows, run_tool  # noqa: F401 (fixtures)


def test_learn_from_this_city_writes_a_model_complete_layout_takes(provider, helsinki, tmp_path):  # noqa: F811
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    model = tmp_path / "helsinki.pt"
    log = Log()
    result = run_tool("coho:learnfromcity", {**helsinki, "STEPS": 10, "OUTPUT": str(model)}, log)
    assert result["OUTPUT"] == str(model) and model.exists()
    adapted = load_gmae(str(model), bvae=load_model(shipped_model("bvae.pt")))     # paired with the shipped VAE
    assert adapted.meta["adapted"]["steps"] <= 10 and adapted.meta["adapted"]["known_blocks"] > 30
    assert any(line.startswith("Adapted to city:") for line in log.lines)
    table = rows(run_tool("coho:completelayout", {**helsinki, "GMAE_MODEL": str(model), "OUTPUT": "memory:"})["OUTPUT"])
    assert any(r["source"] == "generated" for r in table)
    log = Log()
    run_tool("coho:completelayout", {**helsinki, "ADAPT": True, "OUTPUT": "memory:"}, log)
    assert any(line.startswith("Adapted to city:") for line in log.lines)


def test_learning_is_cancelled_between_steps_and_never_replaces_an_input(provider, helsinki, tmp_path):  # noqa: F811
    from coho_qgis.processing.learn_city import LearnFromCity
    from engine.common.resources import shipped_model

    class Cancelling(QgsProcessingFeedback):
        def setProgressText(self, text):  # noqa: N802
            super().setProgressText(text)
            if text.startswith("adapting: step 2/"):
                self.cancel()

    out = tmp_path / "model.pt"
    algorithm = LearnFromCity()
    algorithm.initAlgorithm()
    params, context, feedback = {**helsinki, "OUTPUT": str(out)}, QgsProcessingContext(), Cancelling()
    assert algorithm.prepareAlgorithm(params, context, feedback)
    with pytest.raises(QgsProcessingException, match="Cancelled: nothing was written"):
        algorithm.processAlgorithm(params, context, feedback)
    assert not out.exists()
    shipped = shipped_model("gmae.pt")
    before = hashlib.sha256(Path(shipped).read_bytes()).hexdigest()
    with pytest.raises(QgsProcessingException, match="destroy that input"):
        run_tool("coho:learnfromcity", {**helsinki, "STEPS": 2, "OUTPUT": shipped})
    assert hashlib.sha256(Path(shipped).read_bytes()).hexdigest() == before
