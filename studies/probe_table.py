"""The socio-economic probe on Queens for three indicators and both classifiers (markdown on stdout).

Usage: /usr/bin/python3 studies/probe_table.py   (out/cities/queens.gpkg from make cities, shipped models)
Each row is ``python3 -m engine probe`` with the same arguments: tertile split, 5-fold cross-validation
grouped by tract; balanced accuracy / ROC AUC out of fold.

The table it reproduces: docs/probe.md, "Queens, with the shipped models (2026-12-21, version 0.10.0)".
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SOCIO = ROOT.parent / "shared" / "data" / "raw" / "socio"
#: name -> (label file, field, higher values are the disadvantaged side)
INDICATORS = {
    "income": (SOCIO / "nycgeo" / "queens_tracts2010_acs2013_2017.geojson", "med_hhinc_est", False),
    "poverty": (SOCIO / "nycgeo" / "queens_tracts2010_acs2013_2017.geojson", "pop_inpov_pct_est", True),
    "svi": (SOCIO / "joined" / "queens_tracts2020_labels.geojson", "Vulnerability_Percentile", True),
}
FEATURES = ("gmae", "shape_only", "building_stats")


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import torch
    from engine.graph.graph_file import read_city_graph
    from engine.evaluation.probe import label_blocks, probe_city, read_labels
    from engine.common.resources import shipped_model
    from engine.models.bvae_model import load_model
    from engine.models.gmae_model import load_gmae
    torch.set_num_threads(2)
    bvae, gmae = load_model(shipped_model("bvae.pt")), load_gmae(shipped_model("gmae.pt"))
    graph = read_city_graph(str(ROOT / "out" / "cities" / "queens.gpkg"))
    print("| indicator | classifier | " + " | ".join(FEATURES) + " | blocks | tracts |")
    print("|---|---|" + "---|" * len(FEATURES) + "---|---|")
    for name, (path, field, higher) in INDICATORS.items():
        polygons, values = read_labels(str(path), field, graph.crs)
        labels = label_blocks(graph, polygons, values, higher_is_disadvantaged=higher)
        used = labels.label >= 0
        for kind in ("svm", "xgboost"):
            scores = probe_city(graph, labels, bvae, gmae, kind)["scores"]
            cells = [f"{scores[f]['balanced_accuracy']:.3f} / {scores[f]['auc']:.3f}" for f in FEATURES]
            print(f"| {name} | {kind} | " + " | ".join(cells) +
                  f" | {int(used.sum())} | {len(np.unique(labels.group[used]))} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
