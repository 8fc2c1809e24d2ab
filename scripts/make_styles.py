"""Write the default building styles as QML files into resources/styles (needs QGIS; run headless)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from qgis.core import QgsApplication, QgsVectorLayer
    app = QgsApplication([], False)
    app.initQgis()
    from coho_qgis.styles import style_buildings, two_and_a_half_d
    out = ROOT / "resources" / "styles"
    out.mkdir(parents=True, exist_ok=True)
    for name, apply in (("buildings_height", style_buildings), ("buildings_25d", two_and_a_half_d)):
        layer = QgsVectorLayer("Polygon?crs=EPSG:3857&field=height:double", name, "memory")
        apply(layer)
        message, ok = layer.saveNamedStyle(str(out / f"{name}.qml"))
        if not ok:
            print(f"{name}: {message}", file=sys.stderr)
            return 1
        print(out / f"{name}.qml")
    app.exitQgis()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
