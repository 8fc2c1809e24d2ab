"""Generation and completion: a run's options (``options``), priority-scheduled sampling (``generate``),
layouts decoded to footprints (``layout``), a whole run (``layout_run``), its file (``layout_file``,
``schema``), style by super nodes (``style``), areas to redesign (``area``), and heights (``heights``,
``height_calibration``, ``decoded_heights``). It imports no training module; ``layout_run`` starts
``training.adapt`` only where a run asks to adapt."""
