"""Stages 3-7, the city graph: road faces polygonised into blocks (``blocks``), buildings assigned to them
(``assign``), the shape features s_i (``features``), edges with centroid distance (``adjacency``); the
whole ``prepare`` stage (``citygraph``) and its GeoPackage (``graph_file``)."""
