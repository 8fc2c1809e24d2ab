"""COHO engine: context-sensitive city layout generation, free of QGIS and Qt.

The package reads as its pipeline, one module a stage:

1. ``sources``     read roads, buildings and land use from any OGR source
2. ``crs``         choose the local metric working CRS
3. ``blocks``      polygonise roads into city blocks and clean the faces
4. ``assign``      assign buildings to blocks, decide known / unknown blocks
5. ``features``    the paper's block shape features s_i
6. ``adjacency``   block edges with centroid distance d_ij, community sampling
7. ``citygraph``   the whole ``prepare`` stage and its GeoPackage file
8. ``codec``       canonical block frame, medial axis (``medial_axis``) and slot grid, both ways
9. ``metrics``     the reconstruction metrics of the paper's Tab. 2 (``codec_eval`` for the codec)
10. ``bvae``       the block VAE (``bvae_data`` its arrays, ``bvae_model`` its file and encoding, ``train_bvae``
                   its training, ``bvae_eval`` Tab. 2)
11. ``dimq``       dimensional quantisation of the latent (``vq`` the codebook baseline)
12. ``gmae``       the graph masked autoencoder (``gmae_model`` a city's codes and the model file,
                   ``train_gmae`` communities and training; generation imports neither training module)
13. ``generate``   priority-scheduled generation (``layout`` completion / generation to footprints,
                   ``layout_file`` its rows and GeoPackage; ``options``
                   the options of a run, ``layout_run`` a whole run: adapting, variants, kept heights;
                   ``adapt`` the GMAE fine-tuned on a city, ``area`` the blocks a redesign regenerates)
14. ``evaluate``   the generation metrics of Tab. 1
15. ``probe``      the socio-economic probe; ``style`` semantic manipulation by super nodes
16. ``heights``    heights for kept buildings that have none (``schema``: the fields of the layouts written)

Shared pieces: ``geometry`` (numpy kernels), ``graph_layers`` (GAT / GCN / SAGE), ``gpkg`` (writing),
``ogr_columns`` (reading layers a batch of columns at a time), ``polygon_store``, ``forked``, ``progress``,
``errors``, ``files`` (output paths checked against the inputs, written complete or not at all),
``plots``, ``cli``.
"""

__version__ = "0.11.1"
