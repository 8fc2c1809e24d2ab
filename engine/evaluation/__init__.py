"""Measuring: reconstruction metrics (``metrics``; ``codec_eval`` the codec, ``bvae_eval`` Tab. 2), the
generation metrics of Tab. 1 (``evaluate``), the socio-economic probe (``probe``) and figures (``plots``)."""
