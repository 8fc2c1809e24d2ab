"""Reading OGR sources: tags, heights, CRS choice, and real OSM files."""

import math

import pytest

from engine.reading.crs import choose_working_crs, is_metric_local, srs_from_user, utm_epsg
from engine.reading.osm_tags import building_height, parse_length_m, parse_other_tags
from engine.reading.source_data import ReadOptions
from engine.reading.sources import read_sources


@pytest.mark.parametrize("text, metres", [
    ("7", 7.0), ("7.5", 7.5), ("7,5", 7.5), ("12 m", 12.0), ("40 ft", 12.192), ("23'", 7.0104),
    ("12'6\"", 3.81), ("-3", None), ("tall", None), ("", None), (None, None), ("0", None)])
def test_parse_length(text, metres):
    value = parse_length_m(text)
    assert (value is None and metres is None) or value == pytest.approx(metres, abs=1e-3)


def test_height_sources_in_order_of_trust():
    assert building_height({"height": "9", "building:levels": "5"}) == (9.0, "height")
    assert building_height({"building:height": "8"}) == (8.0, "building:height")
    assert building_height({"building:levels": "4"}) == (12.0, "levels")
    height, source = building_height({"building": "yes"})
    assert math.isnan(height) and source == "missing"


def test_other_tags_hstore():
    tags = parse_other_tags('"height"=>"7.5","building:levels"=>"2","name"=>"say \\"hi\\""')
    assert tags == {"height": "7.5", "building:levels": "2", "name": 'say "hi"'}


def test_utm_zones():
    assert utm_epsg(-73.75, 40.7) == 32618
    assert utm_epsg(24.94, 60.17) == 32635
    assert utm_epsg(151.2, -33.9) == 32756


def test_working_crs_keeps_local_metric_and_replaces_degrees_and_web_mercator():
    utm = srs_from_user("EPSG:32618")
    assert is_metric_local(utm) and choose_working_crs(utm, (600000, 4500000)).IsSame(utm)
    for source, centre in (("EPSG:4326", (-73.75, 40.7)), ("EPSG:3857", (-8210000.0, 4970000.0))):
        working = choose_working_crs(srs_from_user(source), centre)
        assert working.GetAuthorityCode(None) == "32618"


def test_read_helsinki_osm(helsinki_pbf):
    data = read_sources([helsinki_pbf])
    assert data.source_crs == "EPSG:4326" and data.working_crs == "EPSG:32635"
    assert len(data.road_wkb) > 300 and len(data.buildings) > 400
    assert all(b.is_valid and b.geom_type == "Polygon" for b in data.buildings)
    x0, y0, x1, y1 = data.roads().bounds
    assert 380000 < x0 < x1 < 392000 and 6668000 < y0 < y1 < 6678000   # metres in UTM 35N
    assert set(data.height_sources) <= {"height", "building:height", "levels", "missing"}
    assert data.height_sources.count("levels") > 50


def test_road_classes_filter_roads(helsinki_pbf):
    everything = read_sources([helsinki_pbf])
    primary = read_sources([helsinki_pbf], options=ReadOptions(road_classes=("primary",)))
    assert 0 < len(primary.road_wkb) < len(everything.road_wkb)


def test_compressed_osm_xml_gzip_and_bzip2():
    from tests.conftest import raw_file
    for relative in ("graphhopper/krems.osm.gz", "osmnx-tests/West-Oakland.osm.bz2"):
        data = read_sources([raw_file(relative)])
        assert len(data.road_wkb) > 10 and len(data.buildings) > 10
        assert data.working_crs.startswith("EPSG:326")


def test_osm_file_not_sorted_by_id_is_read():
    """Northern Moscow's extract lists its nodes out of id order, which GDAL's fast OSM index refuses."""
    from tests.conftest import raw_file
    path = raw_file("graphhopper/moscow.osm.gz")
    data = read_sources([path])
    assert len(data.road_wkb) > 100 and len(data.buildings) > 500
    assert data.working_crs == "EPSG:32637"


def test_osm_file_without_a_bounding_box_in_its_header():
    """GDAL gives such a file's layers no extent (GetExtent() returns numbers near 0): the working CRS comes
    from the features, not from UTM zone 31 at 0 degrees east."""
    from tests.conftest import raw_file
    data = read_sources([raw_file("valhalla/bus.osm.pbf")])           # Heidelberg, 8.7 degrees east
    assert data.working_crs == "EPSG:32632"


def test_osm_file_not_sorted_whose_error_only_the_handler_sees():
    """GDAL raises on Reisterstown's unsorted nodes without its message (or ends the layer early): the error
    handler notes it and the file is read again with the general index, whole."""
    from tests.conftest import raw_file
    data = read_sources([raw_file("conveyal-r5-history/reisterstown-via-restriction.pbf")])
    assert data.working_crs == "EPSG:32618"
    assert len(data.road_wkb) > 2000 and len(data.buildings) == 27567


def test_mapbox_streets_tunnels_are_dropped():
    """Mapbox Streets vector tiles mark tunnels as structure = tunnel (no tunnel field)."""
    from tests.conftest import raw_file
    data = read_sources([raw_file("openlayers/vienna-streets-v6.gpkg")])
    assert data.report["roads_tunnel_skipped"] == 59
    kept = read_sources([raw_file("openlayers/vienna-streets-v6.gpkg")], options=ReadOptions(drop_tunnels=False))
    assert "roads_tunnel_skipped" not in kept.report and len(kept.road_wkb) > len(data.road_wkb)
