"""Socio-economic probe: label join and quantiles on real Queens tracts, grouped folds, output, bad inputs."""

import numpy as np
import pytest
from shapely.geometry import box

from engine.common.errors import InputError
from engine.evaluation.probe import grouped_cv, label_blocks, probe_city, read_labels, write_probe
from tests.conftest import raw_file

TRACTS = "socio/nycgeo/queens_tracts2010_acs2013_2017.geojson"


@pytest.fixture(scope="module")
def tracts(queens_window_graph):
    return read_labels(raw_file(TRACTS), "med_hhinc_est", queens_window_graph.crs)


def test_label_join_and_tertiles_on_real_tracts(queens_window_graph, tracts):
    polygons, values = tracts
    labels = label_blocks(queens_window_graph, polygons, values)
    known = np.isfinite(labels.value)
    assert known.mean() > 0.9                                         # the window lies inside Queens' tracts
    lo, hi = np.quantile(labels.value[known], [1 / 3, 2 / 3])
    assert np.all(labels.value[labels.label == 1] <= lo)             # low income: disadvantaged
    assert np.all(labels.value[labels.label == 0] >= hi)
    assert set(np.unique(labels.label)) == {-1, 0, 1}
    flipped = label_blocks(queens_window_graph, polygons, values, higher_is_disadvantaged=True)
    both = (labels.label >= 0)
    assert np.all(flipped.label[both] == 1 - labels.label[both])


def test_grouped_folds_never_split_a_tract(queens_window_graph, tracts):
    labels = label_blocks(queens_window_graph, *tracts)
    result = grouped_cv(queens_window_graph.features, labels, "svm")
    used = labels.label >= 0
    for group in np.unique(labels.group[used]):
        assert len(set(result["fold"][used & (labels.group == group)].tolist())) == 1
    assert 0.0 <= result["scores"]["balanced_accuracy"] <= 1.0 and result["scores"]["n_groups"] >= 2


def test_probe_output_schema(tmp_path, queens_window_graph, tracts, tiny_models):
    from osgeo import ogr
    bvae, gmae = tiny_models[0], tiny_models[1]
    labels = label_blocks(queens_window_graph, *tracts)
    result = probe_city(queens_window_graph, labels, bvae, gmae, "xgboost")
    assert set(result["scores"]) == {"gmae", "shape_only", "building_stats"}
    path = str(tmp_path / "probe.gpkg")
    write_probe(path, queens_window_graph, labels, result)
    data = ogr.Open(path)                 # keep the dataset alive while its layer is used
    layer = data.GetLayerByName("blocks")
    d = layer.GetLayerDefn()
    assert {"p_disadvantaged", "predicted", "label", "fold"} <= {d.GetFieldDefn(i).GetName() for i in range(d.GetFieldCount())}
    assert layer.GetFeatureCount() == queens_window_graph.n_blocks


def test_bad_label_inputs(queens_window_graph, tracts):
    with pytest.raises(InputError, match="not numeric"):
        read_labels(raw_file(TRACTS), "nta_name", queens_window_graph.crs)
    with pytest.raises(InputError, match="no field"):
        read_labels(raw_file(TRACTS), "no_such_field", queens_window_graph.crs)
    far = [box(0, 0, 10, 10)]
    with pytest.raises(InputError, match="overlap no block"):
        label_blocks(queens_window_graph, far, np.array([1.0]))
    polygons, values = tracts
    groups = label_blocks(queens_window_graph, polygons, values).group
    busiest = int(np.bincount(groups[groups >= 0]).argmax())
    one_tract = label_blocks(queens_window_graph, [polygons[busiest]], values[busiest:busiest + 1])
    with pytest.raises(InputError, match="too few|one label polygon|only one class"):
        grouped_cv(queens_window_graph.features, one_tract, "svm")
