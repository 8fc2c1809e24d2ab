"""Bad input gets a clear error naming the problem (or a documented handling); inputs never change."""

import subprocess
import sys

import numpy as np
import pytest
from shapely.geometry import LineString, MultiPolygon, Polygon, box

from engine.common.errors import InputError
from engine.graph.citygraph import prepare
from engine.graph.graph_file import read_city_graph
from tests.conftest import ROOT, digest
from tests.engine.vectors import grid_roads, write_layer


def test_empty_layer(tmp_path):
    path = write_layer(str(tmp_path / "empty.gpkg"), [])
    with pytest.raises(InputError, match="empty|no road"):
        prepare([path])


def test_not_geodata(tmp_path):
    path = tmp_path / "notes.gpkg"
    path.write_text("this is not a GeoPackage\n")
    with pytest.raises(InputError, match="not a vector data source"):
        prepare([str(path)])


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        prepare([str(tmp_path / "nowhere.osm.pbf")])


def test_layer_without_crs(tmp_path):
    path = write_layer(str(tmp_path / "nocrs.gpkg"), grid_roads(), epsg=None)
    with pytest.raises(InputError, match="no CRS"):
        prepare([path])


def test_geographic_crs_is_reprojected_to_utm(tmp_path):
    from shapely import affinity
    # the same 3 x 3 grid of 100 m blocks near (-73.75, 40.70), written in lon/lat degrees
    lines = [affinity.scale(affinity.translate(l, -600000, -4500000), 1 / 84400.0, 1 / 111000.0, origin=(0, 0))
             for l in grid_roads()]
    lines = [affinity.translate(l, -73.75, 40.70) for l in lines]
    graph = prepare([write_layer(str(tmp_path / "wgs84.geojson"), lines, epsg=4326, driver="GeoJSON")])
    assert graph.crs == "EPSG:32618" and graph.n_blocks == 9
    assert np.allclose(graph.features[:, 1], 10000.0, rtol=0.03)     # 100 m x 100 m blocks, in metres


def test_lines_that_enclose_nothing(tmp_path):
    lines = [LineString([(0, 0), (500, 0)]), LineString([(0, 100), (500, 100)])]
    with pytest.raises(InputError, match="enclose no area|no city block"):
        prepare([write_layer(str(tmp_path / "parallel.gpkg"), lines)], options=_no_closing())


def _no_closing():
    from engine.graph.blocks import BlockOptions
    from engine.graph.citygraph import PrepareOptions
    return PrepareOptions(blocks=BlockOptions(close_boundary=False))


def test_invalid_and_multipart_buildings_are_repaired_and_split(tmp_path):
    roads = write_layer(str(tmp_path / "roads.gpkg"), grid_roads())
    bowtie = Polygon([(600010, 4500010), (600040, 4500040), (600040, 4500010), (600010, 4500040)])
    pair = MultiPolygon([box(600110, 4500110, 600130, 4500130), box(600150, 4500150, 600170, 4500170)])
    houses = write_layer(str(tmp_path / "houses.gpkg"), [bowtie, pair], fields={"height": ["6", "9"]})
    before = (digest(roads), digest(houses))
    graph = prepare([roads, houses])
    report = graph.metadata["report"]
    assert '"buildings_invalid_repaired": 1' in report and '"buildings_multipart_exploded": 2' in report
    assert len(graph.buildings) == 4 and all(b.is_valid for b in graph.buildings)   # bowtie -> 2 triangles
    assert sorted(graph.heights.tolist()) == [6.0, 6.0, 9.0, 9.0]
    assert (digest(roads), digest(houses)) == before


def test_buildings_outside_all_blocks_stay_unassigned(tmp_path):
    roads = write_layer(str(tmp_path / "roads.gpkg"), grid_roads())
    inside, outside = box(600010, 4500010, 600030, 4500030), box(599000, 4499000, 599020, 4499020)
    graph = prepare([roads, write_layer(str(tmp_path / "b.gpkg"), [inside, outside])])
    assert graph.building_block.tolist()[1] == -1 and graph.building_block[0] >= 0
    assert graph.summary()["buildings_assigned"] == 1


def test_reading_a_file_that_is_not_a_city_graph(tmp_path, helsinki_pbf):
    with pytest.raises(InputError, match="not a COHO city graph|not a GeoPackage"):
        read_city_graph(helsinki_pbf)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "engine", *args], cwd=ROOT, capture_output=True, text=True)


def test_cli_reports_errors_without_traceback(tmp_path):
    result = run_cli("prepare", str(tmp_path / "missing.pbf"), "-o", str(tmp_path / "x.gpkg"))
    assert result.returncode == 2 and "error:" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "x.gpkg").exists()


def test_cli_refuses_to_overwrite_its_input(tmp_path):
    roads = write_layer(str(tmp_path / "roads.gpkg"), grid_roads())
    before = digest(roads)
    result = run_cli("prepare", roads, "-o", roads)
    assert result.returncode == 2 and "never overwritten" in result.stderr and digest(roads) == before
