"""What the plugin's OSR reprojection costs against ``QgsCoordinateTransform``: footprints written back
from the working CRS (UTM 18N) to EPSG:4326, as ``qgis_io.write_records`` does; docs/performance.md.

Usage: QT_QPA_PLATFORM=offscreen /usr/bin/python3 studies/reprojection_timing.py [--n 50000] [--repeats 3]

Prints the best of ``--repeats`` timings of each for ``--n`` copies of a 10 x 12 m footprint in Queens.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=50000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from qgis.core import (QgsApplication, QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsGeometry,
                           QgsProject)
    app = QgsApplication([], False)
    app.initQgis()
    from coho_qgis.reprojection import Reprojection
    working, output = QgsCoordinateReferenceSystem("EPSG:32618"), QgsCoordinateReferenceSystem("EPSG:4326")
    footprint = bytes(QgsGeometry.fromWkt("Polygon ((590000 4510000, 590010 4510000, 590010 4510012, "
                                          "590000 4510012, 590000 4510000))").asWkb())
    ours, theirs = Reprojection(working, output), QgsCoordinateTransform(working, output, QgsProject.instance())

    def with_osr():
        for _ in range(args.n):
            ours.wkb(footprint)

    def with_qgis():
        for _ in range(args.n):
            geometry = QgsGeometry()
            geometry.fromWkb(footprint)
            geometry.transform(theirs)

    for name, work in (("OSR (coho_qgis.reprojection)", with_osr), ("QgsCoordinateTransform", with_qgis)):
        best = float("inf")
        for _ in range(args.repeats):
            start = time.perf_counter()
            work()
            best = min(best, time.perf_counter() - start)
        print(f"{name}: {best:.2f} s for {args.n:,} footprints")
    app.exitQgis()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
