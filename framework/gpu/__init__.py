"""The CUDA backend (``run.backend = "cuda"``): the chunk loop of a scene generated for the GPU from
the same components as the CPU loop, one thread block per system (see :mod:`.backend`). Needs
``numba-cuda`` (``pip install "rheosim[cuda]"``) and a GPU, or ``NUMBA_ENABLE_CUDASIM=1`` (the
CUDA simulator: exact but slow, for tests)."""
