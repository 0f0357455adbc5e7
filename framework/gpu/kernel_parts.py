"""What every generated GPU kernel (one block, and the large path) is built from: the globals it
runs with (the scene's kernels compiled for the device) and the observers' fragments with their
fields filled; and whether the CUDA simulator runs them."""
from __future__ import annotations

import math
import os
import textwrap

import numpy as np

from rheosim.core.source_text import fill
from rheosim.geometry.neighbours import sigma_min
from rheosim.gpu.device import device_function


def simulated() -> bool:
    """True under the CUDA simulator (NUMBA_ENABLE_CUDASIM=1)."""
    return os.environ.get("NUMBA_ENABLE_CUDASIM", "0") == "1"


def observer_fragments(spec, index: str = "") -> list[tuple[list[str], str, str]]:
    """Per observer k: its accumulator names ``o{k}_a{m}``, its pair fragment and its finish fragment
    with their fields filled (buffer ``b{k}``, row ``row{k}``, parameters ``Q{k}{index}``)."""
    out = []
    for k, obs in enumerate(spec.observers):
        names = [f"o{k}_a{m}" for m in range(obs.n_accumulators)]
        fields = {f"acc{m}": a for m, a in enumerate(names)} | {"buf": f"b{k}", "row": f"row{k}", "p": f"Q{k}{index}"}
        out.append((names, fill(textwrap.dedent(obs.pair_code), fields), fill(textwrap.dedent(obs.finish_code), fields)))
    return out


def device_namespace(spec) -> dict:
    """The globals of a generated kernel: cuda, math, np and the scene's kernels compiled for the
    device (``bnd_minimum_image``, ``bnd_wrap``, ``pot{k}``, ``noise_kernel``, ``sigma_min``)."""
    from numba import cuda

    ns = {"cuda": cuda, "math": math, "np": np, "sigma_min": device_function(sigma_min),
          "bnd_minimum_image": device_function(spec.boundary.minimum_image),
          "bnd_wrap": device_function(spec.boundary.wrap)}
    for k, pot in enumerate(spec.potentials):
        ns[f"pot{k}"] = device_function(pot.kernel)
    if spec.noise is not None:
        ns["noise_kernel"] = device_function(spec.noise.kernel)
    return ns
