"""What every stage shares: the one input error (``errors``), progress reporting, torch threads and the
garbage collector (``runtime``), output files checked and written complete or not at all (``files``,
``gpkg``, ``model_file``), forked workers, numpy geometry kernels, WKB polygon stores, the shipped models' folder."""
