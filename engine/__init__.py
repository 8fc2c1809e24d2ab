"""COHO engine: context-sensitive city layout generation, free of QGIS and Qt.

The package reads as its pipeline, one module a stage:

1. ``sources``   read roads, buildings and land use from any OGR source
2. ``crs``       choose the local metric working CRS
3. ``blocks``    polygonise roads into city blocks and clean the faces
4. ``assign``    assign buildings to blocks, decide known / unknown blocks
5. ``features``  the paper's block shape features s_i
6. ``adjacency`` block edges with centroid distance d_ij, community sampling
7. ``citygraph`` the whole ``prepare`` stage and its GeoPackage file
8. ``codec``     canonical block frame, medial axis and slot grid, both ways
9. ``metrics``   the reconstruction metrics of the paper's Tab. 2
"""

__version__ = "0.1.0"
