"""Training the models: the block VAE (``train_bvae``), the GMAE on 500 m communities (``train_gmae``),
several processes (``distributed``), and adapting the shipped GMAE to one city (``adapt``)."""
