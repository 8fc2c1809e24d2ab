"""COHO engine: context-sensitive city layout generation, free of QGIS and Qt.

One folder a stage, in pipeline order; a module imports only from its own stage or an earlier one::

    reading      roads, buildings, land use from any OGR source -> local metric CRS      (stages 1-2)
       |
    graph        faces -> blocks, buildings -> blocks, features s_i, edges d_ij,
       |         the city graph GeoPackage                                              (stages 3-7)
    footprints   a block's buildings <-> slot grid (canonical frame, medial axis), tidying  (stage 8)
       |
    models       block VAE + DIM-Q codes (L = 20), GMAE (GAT, D = 3), their files
       |    \\
       |     training     train-bvae, train-gmae (500 m communities): the model files
       |
    generation   options -> (the GMAE adapted to the city, where asked) -> priority-scheduled
       |         sampling (cosine, T = 12) -> decoded, tidied layouts with heights -> GeoPackage
    evaluation   Tab. 1 / Tab. 2 metrics, the socio-economic probe, figures
       |
    cli          ``python3 -m engine COMMAND``

``common`` (errors, progress, runtime, files written complete or not at all, geometry kernels) serves
every stage. Generation imports nothing from training: adapting the GMAE to one city
(``generation.adapt``) fine-tunes with the batches and loss training uses, which live in
``models.gmae_batches``.
"""

__version__ = "0.12.0"
