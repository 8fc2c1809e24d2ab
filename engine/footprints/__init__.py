"""Stage 8, a block's buildings as numbers and back: the canonical frame and medial axis (``medial_axis``),
the slot grid codec (``codec``), and tidying generated footprints inside their block (``tidy``)."""
