"""Stages 1-2, reading: roads, buildings and land use from any OGR source (``sources``; what tags mean:
``osm_tags``; opening layers: ``ogr_layers``, ``ogr_columns``), stray features left out (``strays``), into
the local metric working CRS (``crs``). ``source_data`` holds what was read."""
