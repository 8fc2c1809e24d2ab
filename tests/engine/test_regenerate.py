"""Redesigning part of a city (issue 27): ``generate --regenerate-area`` / ``--regenerate-blocks`` on the demo
city (Helsinki) with the shipped models: every building outside the area kept as it was, nothing generated
outside it, known-empty blocks left empty unless asked, variants that differ and repeat under their seeds,
and bad areas refused with one line."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from osgeo import ogr, osr
from shapely.geometry import Point

from tests.conftest import ROOT
from tests.engine.test_completion import demo_graph, shipped  # noqa: F401 (fixtures)

RADIUS_M = 250.0


def area_file(graph, path, radius=RADIUS_M, centre=None):
    """A one-polygon area around the city's centre, written in WGS 84 (not the city's CRS)."""
    from engine.reading.crs import srs_from_user
    centre = graph.centroids.mean(0) if centre is None else centre
    geometry = ogr.CreateGeometryFromWkb(Point(*centre).buffer(radius).wkb)
    wgs84 = osr.SpatialReference()
    wgs84.ImportFromEPSG(4326)
    wgs84.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    geometry.Transform(osr.CoordinateTransformation(srs_from_user(graph.crs), wgs84))
    data = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    layer = data.CreateLayer("area", wgs84, ogr.wkbPolygon)
    feature = ogr.Feature(layer.GetLayerDefn())
    feature.SetGeometry(geometry)
    layer.CreateFeature(feature)
    data = None
    return str(path)


def layer_rows(path, name):
    data = ogr.Open(str(path))
    layer = data.GetLayerByName(name)
    return [(f.GetGeometryRef().ExportToWkb(), f.GetField("block_id"), f.GetField("source"), f.GetField("source_id"),
             f.GetField("height")) for f in layer]


def footprint(geometry):
    """A footprint's area and centroid, to the millimetre."""
    centre = geometry.Centroid()
    return round(geometry.GetArea(), 3), round(centre.GetX(), 3), round(centre.GetY(), 3)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "engine", *map(str, args)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)


@pytest.fixture(scope="module")
def city_file(demo_graph, tmp_path_factory):  # noqa: F811
    from engine.graph.graph_file import write_city_graph
    path = tmp_path_factory.mktemp("city") / "helsinki.gpkg"
    write_city_graph(demo_graph, str(path))
    return path


def test_a_regenerated_area_keeps_every_other_building_and_variants_differ(demo_graph, city_file, tmp_path):  # noqa: F811
    from engine.generation.area import blocks_in_area
    from engine.graph.graph_file import read_city_graph
    graph = read_city_graph(str(city_file))
    area = area_file(graph, tmp_path / "area.gpkg")
    inside = blocks_in_area(graph, area)
    assert 3 <= inside.sum() < graph.n_blocks / 2
    out = tmp_path / "variants.gpkg"
    run = cli("generate", city_file, "--regenerate-area", area, "--variants", 2, "--seed", 5, "-o", out, "--quiet")
    assert run.returncode == 0, run.stderr
    outside = ~np.isin(graph.building_block, np.flatnonzero(inside))
    expected = sorted(graph.building_source_ids[i] for i in np.flatnonzero(outside))
    variants = [layer_rows(out, name) for name in ("buildings", "buildings_2")]
    for rows in variants:
        kept = [r for r in rows if r[2] != "generated"]
        assert sorted(r[3] for r in kept) == expected                      # every building outside, once
        assert sorted((r[3], footprint(ogr.CreateGeometryFromWkb(r[0]))) for r in kept) == sorted(
            (graph.building_source_ids[i], footprint(ogr.CreateGeometryFromWkb(graph.buildings[i].wkb)))
            for i in np.flatnonzero(outside))                              # each as it was
        made = [r for r in rows if r[2] == "generated"]
        assert made and all(inside[r[1]] for r in made)                    # nothing generated outside
    assert [r[0] for r in variants[0] if r[2] == "generated"] != [r[0] for r in variants[1] if r[2] == "generated"]
    again = tmp_path / "again.gpkg"
    assert cli("generate", city_file, "--regenerate-area", area, "--seed", 6, "-o", again, "--quiet").returncode == 0
    assert layer_rows(again, "buildings") == variants[1]                   # variant 2 is seed 6's layout
    # evaluate picks a variant explicitly
    refused = cli("evaluate", "--real", city_file, "--generated", out)
    assert refused.returncode == 2 and "choose one (--variant 1 to 2)" in refused.stderr
    assert cli("evaluate", "--real", city_file, "--generated", out, "--variant", 2).returncode == 0


def test_known_empty_blocks_of_the_area_stay_empty_unless_asked(demo_graph, shipped):  # noqa: F811
    from engine.generation.area import blocks_of_ids
    from engine.generation.layout import complete_city, regenerated_blocks
    empty = np.flatnonzero(demo_graph.known & (demo_graph.n_buildings_per_block == 0))
    occupied = np.flatnonzero(demo_graph.n_buildings_per_block > 0)
    assert len(empty) and len(occupied)
    chosen = blocks_of_ids(demo_graph, [int(empty[0]), int(occupied[0])])
    assert regenerated_blocks(demo_graph, chosen).tolist() == (np.arange(demo_graph.n_blocks) == occupied[0]).tolist()
    assert regenerated_blocks(demo_graph, chosen, fill_empty=True).tolist() == chosen.tolist()
    layout = complete_city(demo_graph, *shipped, regenerate=chosen)
    assert set(int(b) for b in layout.generated_blocks) == {int(occupied[0])}
    assert not any(o == -1 and b == empty[0] for o, b in zip(layout.origin, layout.block))


def test_bad_areas_and_options_are_refused_with_one_line(demo_graph, city_file, tmp_path):  # noqa: F811
    far = area_file(demo_graph, tmp_path / "far.gpkg", centre=demo_graph.centroids.mean(0) + 50_000.0)
    lines = tmp_path / "lines.gpkg"
    data = ogr.GetDriverByName("GPKG").CreateDataSource(str(lines))
    data.CreateLayer("roads", osr.SpatialReference(), ogr.wkbLineString)
    data = None
    for args, message in (((("--regenerate-area", far)), "has its centroid inside the area"),
                          ((("--regenerate-area", f"{lines}|layername=roads")), "holds no polygon"),
                          ((("--regenerate-blocks", "0,99999")), "is not a block of"),
                          ((("--fill-empty",)), "--fill-empty belongs to a redesign"),
                          ((("--regenerate-blocks", "0", "--prior-fraction", "0.5")), "not allowed with")):
        run = cli("generate", city_file, *args, "-o", tmp_path / "out.gpkg", "--quiet")
        assert run.returncode == 2 and run.stderr.startswith("error:") and message in run.stderr, (args, run.stderr)
        assert run.stderr.strip().count("\n") == 0 and not (tmp_path / "out.gpkg").exists()


def test_each_block_given_as_the_area_selects_itself_whatever_its_shape(demo_graph):  # noqa: F811
    """A block's own polygon as the area (a block selected on the map) selects that block alone, also a U- or
    L-shaped one whose centroid lies outside it (Helsinki has 5)."""
    from engine.generation.area import blocks_in_polygons
    outside = [b for b, block in enumerate(demo_graph.blocks) if not block.intersects(Point(*demo_graph.centroids[b]))]
    assert outside, "the demo city should have a block whose centroid lies outside it"
    for b in outside + [0, demo_graph.n_blocks - 1]:
        chosen = blocks_in_polygons(demo_graph, demo_graph.blocks[b].buffer(-0.01))
        assert np.flatnonzero(chosen).tolist() == [b]
