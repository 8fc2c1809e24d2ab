"""Generation and completion: a run's options (``options``), priority-scheduled sampling (``generate``),
layouts decoded to footprints (``layout``), a whole run (``layout_run``: adapting first where asked,
variants, kept heights), its file (``layout_file``, ``schema``), the GMAE adapted to one city (``adapt``),
style by super nodes (``style``), areas to redesign (``area``), and heights (``heights``,
``height_calibration``, ``decoded_heights``). It imports no training module."""
