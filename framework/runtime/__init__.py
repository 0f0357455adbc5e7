"""The runtime layer: the Simulation (its chunked run, stops and checkpoints), the stiffness
calibration that runs before one is built, progress, interrupts and the GPU ensemble."""
