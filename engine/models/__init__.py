"""The networks and what they run on: graph layers (``graph_layers``), the block VAE (``bvae``; its arrays
``bvae_data``, its file and encoding ``bvae_model``), DIM-Q (``dimq``; ``vq`` the codebook baseline), the
GMAE (``gmae``; a city's codes and its file ``gmae_model``; community batches and the masked loss
``gmae_batches``). Nothing here trains."""
