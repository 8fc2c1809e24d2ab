"""Training the shipped models: the block VAE (``train_bvae``), the GMAE on 500 m communities
(``train_gmae``; its batches and loss in ``models.gmae_batches``) and several processes (``distributed``)."""
