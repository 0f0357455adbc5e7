"""The sweeps layer: one sweep point's run and commits, the sweep runner (processes, dask, GPU
ensembles) and the recipe runner."""
