"""The socio-economic probe (COHO supplement Sec. 5): a classifier on the GMAE's context features.

Label polygons (e.g. census tracts) are joined to blocks by the block centroid. Blocks whose value lies below
the ``low`` quantile are one class and above the ``high`` quantile the other (``disadvantaged`` is the low
side, or the high side with ``higher_is_disadvantaged``, e.g. for a poverty rate); blocks in between are not
used. A linear-probe-like classifier (SVM or XGBoost) is scored under cross-validation grouped by label
polygon, so the blocks of one tract never sit on both sides of a split, on three feature sets: the GMAE
features F, the shape features s_i alone, and per-block building statistics (count, coverage, mean height).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Dict

import numpy as np
from osgeo import ogr, osr
from shapely import wkb

from ..common.errors import InputError
from ..common.geometry import points_in_polygons
from ..graph.citygraph import CityGraph
from ..models.gmae import GMAE
from ..models.gmae_model import CityCodes, graph_tensors
from ..models.graph_layers import TableNeighbours
from ..reading.crs import srs_from_user

CLASSIFIERS = ("svm", "xgboost")


def read_labels(path: str, field: str, crs: str):
    """Polygons and numeric values of ``field`` from a polygon source, in the city graph's CRS. A layer
    without a CRS (or with GeoPackage's undefined one), without polygons, or with a polygon that has a
    coordinate that is not a finite number or cannot be transformed is an InputError."""
    from ..reading.ogr_layers import wkb_is_finite
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    try:
        data = ogr.Open(path)
    except RuntimeError as err:
        raise InputError(f"{path}: not a vector data source GDAL can read ({err})") from err
    if data is None or data.GetLayerCount() == 0:
        raise InputError(f"{path}: not a vector data source GDAL can read")
    layer = data.GetLayer(0)
    index = layer.GetLayerDefn().GetFieldIndex(field)
    if index < 0:
        names = [layer.GetLayerDefn().GetFieldDefn(i).GetName() for i in range(layer.GetLayerDefn().GetFieldCount())]
        raise InputError(f"{path}: no field {field!r} (fields: {', '.join(names)})")
    kind = layer.GetLayerDefn().GetFieldDefn(index).GetType()
    if kind not in (ogr.OFTInteger, ogr.OFTInteger64, ogr.OFTReal):
        raise InputError(f"{path}: field {field!r} is not numeric")
    source = layer.GetSpatialRef()
    undefined = source is not None and (source.GetName() or "").lower().startswith("undefined")
    if source is None or undefined or not source.ExportToWkt() or source.IsLocal():
        raise InputError(f"{path}: the label layer has no CRS; give it one (e.g. in QGIS: Assign projection)")
    source = source.Clone()
    source.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    try:
        transform = osr.CoordinateTransformation(source, srs_from_user(crs))
    except RuntimeError as err:
        raise InputError(f"{path}: no transformation from the label layer's CRS to the city's ({err})") from err
    polygons, values = [], []
    for feature in layer:
        geometry = feature.GetGeometryRef()
        if geometry is None or geometry.IsEmpty():
            continue
        if ogr.GT_Flatten(geometry.GetGeometryType()) not in (ogr.wkbPolygon, ogr.wkbMultiPolygon):
            continue
        if not wkb_is_finite(bytes(geometry.ExportToWkb(ogr.wkbNDR))):
            raise InputError(f"{path}: label polygon {feature.GetFID()} has a coordinate that is not a finite number")
        geometry = geometry.Clone()
        try:
            failed = geometry.Transform(transform) != 0
        except RuntimeError:
            failed = True
        shape_wkb = bytes(geometry.ExportToWkb(ogr.wkbNDR))
        if failed or not wkb_is_finite(shape_wkb):
            raise InputError(f"{path}: label polygon {feature.GetFID()} cannot be transformed to the city's CRS: "
                             f"is the layer's CRS right?")
        shape = wkb.loads(shape_wkb)
        polygons.append(shape if shape.is_valid else shape.buffer(0))
        value = feature.GetField(index)
        values.append(np.nan if value is None else float(value))
    if not polygons:
        raise InputError(f"{path}: the label layer {layer.GetName()!r} has no polygon")
    return polygons, np.array(values)


@dataclass
class Labels:
    value: np.ndarray    # (n,) the label polygon's value per block (NaN: none)
    group: np.ndarray    # (n,) the label polygon index per block (-1: none)
    label: np.ndarray    # (n,) 1 disadvantaged, 0 advantaged, -1 not used


def label_blocks(graph: CityGraph, polygons, values: np.ndarray, low: float = 1 / 3, high: float = 2 / 3,
                 higher_is_disadvantaged: bool = False) -> Labels:
    if not 0.0 < low <= high < 1.0:
        raise InputError(f"quantiles must satisfy 0 < low <= high < 1, not {low}, {high}")
    group = points_in_polygons(polygons, graph.centroids[:, 0], graph.centroids[:, 1])
    if (group >= 0).sum() == 0:
        raise InputError("the label polygons overlap no block of the city")
    value = np.where(group >= 0, values[np.maximum(group, 0)], np.nan)
    known = np.isfinite(value)
    if not known.any():
        raise InputError("the label polygons that hold blocks have no value (NULL, NaN or infinite) in the "
                         "field: no block can be labelled")
    value = np.where(known, value, np.nan)
    lo, hi = np.quantile(value[known], [low, high])
    label = np.full(graph.n_blocks, -1)
    below, above = known & (value <= lo), known & (value >= hi)
    label[below] = 0 if higher_is_disadvantaged else 1
    label[above] = 1 if higher_is_disadvantaged else 0
    if lo == hi:
        label[below & above] = -1
    return Labels(value, np.where(known, group, -1), label)


def gmae_features(model: GMAE, codes: CityCodes) -> np.ndarray:
    """The GMAE context features F of every block, every known code visible."""
    batch = graph_tensors(codes.q, ~codes.has_code, codes.s, [tuple(e) for e in codes.edges], codes.centroids)
    import torch
    with torch.inference_mode():
        return model.encode(batch["q"], batch["masked"], batch["s"], TableNeighbours(batch["table"], batch["mask"]),
                            batch["distance"]).numpy()


def building_stats(graph: CityGraph) -> np.ndarray:
    n = graph.n_buildings_per_block.astype(float)
    area = np.zeros(graph.n_blocks)
    height = np.full(graph.n_blocks, np.nan)
    for b in range(graph.n_blocks):
        members = graph.buildings_of(b)
        if len(members):
            area[b] = sum(graph.buildings[i].area for i in members) / graph.blocks[b].area
            h = graph.heights[members]
            height[b] = np.nanmean(h) if np.isfinite(h).any() else np.nan
    return np.column_stack([n, area, np.nan_to_num(height, nan=0.0)])


def classifier(kind: str, seed: int):
    if kind == "svm":
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler
        from sklearn.svm import SVC
        return make_pipeline(StandardScaler(), SVC(kernel="linear", C=0.1, class_weight="balanced",
                                                   probability=True, random_state=seed))
    if kind == "xgboost":
        from xgboost import XGBClassifier
        return XGBClassifier(n_estimators=200, max_depth=3, learning_rate=0.1, subsample=0.8, random_state=seed,
                             n_jobs=2, verbosity=0)
    raise InputError(f"unknown classifier {kind!r}: one of {', '.join(CLASSIFIERS)}")


def grouped_cv(features: np.ndarray, labels: Labels, kind: str = "svm", folds: int = 5, seed: int = 0) -> Dict:
    """Out-of-fold probabilities and scores under GroupKFold by label polygon."""
    from sklearn.metrics import accuracy_score, balanced_accuracy_score, roc_auc_score
    from sklearn.model_selection import GroupKFold
    used = np.flatnonzero(labels.label >= 0)
    y, groups = labels.label[used], labels.group[used]
    if len(used) < 20 or len(np.unique(y)) < 2:
        raise InputError(f"too few labelled blocks ({len(used)}) or only one class: widen the quantiles")
    n_groups = len(np.unique(groups))
    splits = min(folds, n_groups)
    if splits < 2:
        raise InputError("all labelled blocks lie in one label polygon: grouped validation is impossible")
    probability = np.full(len(labels.label), np.nan)
    fold = np.full(len(labels.label), -1)
    for k, (train, test) in enumerate(GroupKFold(n_splits=splits).split(features[used], y, groups)):
        if len(np.unique(y[train])) < 2:
            continue
        model = classifier(kind, seed).fit(features[used][train], y[train])
        probability[used[test]] = model.predict_proba(features[used][test])[:, 1]
        fold[used[test]] = k
    scored = used[np.isfinite(probability[used])]
    truth, p = labels.label[scored], probability[scored]
    predicted = (p >= 0.5).astype(int)
    return {"probability": probability, "fold": fold,
            "scores": {"accuracy": float(accuracy_score(truth, predicted)),
                       "balanced_accuracy": float(balanced_accuracy_score(truth, predicted)),
                       "auc": float(roc_auc_score(truth, p)) if len(np.unique(truth)) > 1 else float("nan"),
                       "n_blocks": int(len(scored)), "n_groups": int(len(np.unique(labels.group[scored])))}}


def probe_city(graph: CityGraph, labels: Labels, bvae, gmae: GMAE, kind: str = "svm", seed: int = 0) -> Dict:
    """Scores of the three feature sets and the GMAE probe's out-of-fold output per block."""
    from ..models.gmae import shape_inputs
    from ..models.gmae_model import city_codes
    codes = city_codes(graph, bvae, seed)
    sets = {"gmae": gmae_features(gmae, codes), "shape_only": shape_inputs(graph.features),
            "building_stats": building_stats(graph)}
    results = {name: grouped_cv(x, labels, kind, seed=seed) for name, x in sets.items()}
    return {"scores": {name: r["scores"] for name, r in results.items()}, "gmae": results["gmae"]}


def write_probe(path: str, graph: CityGraph, labels: Labels, result: Dict) -> None:
    from ..common.gpkg import GeoPackageDraft, add_layer, write_geopackage, write_records
    probability, fold = result["gmae"]["probability"], result["gmae"]["fold"]

    def fill(dataset: GeoPackageDraft) -> None:
        layer = add_layer(dataset, "blocks", srs_from_user(graph.crs), ogr.wkbPolygon, [
            ("block_id", "int"), ("p_disadvantaged", "real"), ("predicted", "int"), ("label", "int"),
            ("fold", "int"), ("value", "real")])
        write_records(layer, ((graph.blocks[b], [
            b, float(probability[b]), int(probability[b] >= 0.5) if np.isfinite(probability[b]) else None,
            int(labels.label[b]) if labels.label[b] >= 0 else None, int(fold[b]) if fold[b] >= 0 else None,
            float(labels.value[b])]) for b in range(graph.n_blocks)))

    write_geopackage(path, fill)
