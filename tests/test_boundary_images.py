"""The boundary owns its geometry (issue 20, item 3): the neighbour lists take the images from the
boundary, proved from outside with two third-party toy boundaries whose images differ from
Lees-Edwards:

* ``toy_tilted``: a static oblique cell, the image above shifted by 0.3 Lx along x whatever the
  box offset (cell_images: the cell lists follow it through its image_shift);
* ``toy_yshift``: the image to the right shifted by 0.25 Ly along y (cell_images = False: its
  pairs are found by testing all of them with its own minimum image).

On every mode that accepts each (serial, sorted, near list, the parallel loop's threaded builders
(checked in tests/test_parallel.py, beside the parallel loop);
on the CUDA backend the large path's device cell list and the one-block path), the list the loop built holds exactly the pairs
of an O(N^2) reference (tests/image_toys.py) under the toy's own minimum image (the one-block path: the
CPU loop's trajectory); the modes that cannot follow the y-shifted images refuse it, naming it; and a boundary whose
declared images disagree with its minimum image is refused before anything runs."""
from __future__ import annotations

import math

import numpy as np
import pytest

import rheosim
from rheosim.scene.specs import SpecError

from image_toys import KINDS, L, N, SKIN, TOYS, reference, toy_state


@pytest.fixture(scope="module")
def toys(tmp_path_factory, toy_plugin_module):
    with toy_plugin_module(tmp_path_factory.mktemp("toy_images"), "toy_images_boundaries", TOYS, KINDS) as mod:
        yield mod


def _scene(kind: str, **run):
    return {"system": {"n": N, "phi": 0.5, "kT": 1.0, "Pe": 0.0, "seed": 3},
            "potentials": [{"kind": "harmonic", "kn": 1000.0}], "noise": {"kind": "brownian"},
            "boundary": {"kind": kind}, "observers": [], "run": {"steps": 1, "skin": SKIN, **run}}


def _listed_pairs(sim) -> set:
    """The pairs of the list the loop built at its first step, as permanent ids (a sorted loop's
    list indexes its working order, ids[k] the id stored at k)."""
    start, nbr = sim._start, sim._nbr
    ids = getattr(sim, "stored_ids", None)
    ids = np.arange(N) if ids is None or len(ids) != N else ids
    out = []
    for k in range(N):
        for m in range(start[k], start[k + 1]):
            a, b = int(ids[k]), int(ids[nbr[m]])
            out.append((min(a, b), max(a, b)))
    assert len(out) == len(set(out)), "a pair listed twice"
    return set(out)


MODES = {"serial": {}, "sorted": {"sort": "cell"}, "near": {"near_list": "on"}}


@pytest.mark.parametrize("kind, modes", [("toy_tilted", ["serial", "sorted", "near"]),
                                         ("toy_yshift", ["serial", "near"])])
def test_lists_hold_the_pairs_of_the_boundarys_own_images(toys, kind, modes):
    st = toy_state(toys, kind)
    image = {"toy_tilted": toys.tilted_minimum_image, "toy_yshift": toys.yshift_minimum_image}[kind]
    want = reference(image, st, SKIN)
    # the images matter: the same disks under plain periodic images have other pairs
    plain = reference(lambda dx, dy, Lx, Ly, off: (dx - Lx * round(dx / Lx), dy - Ly * round(dy / Ly)), st, SKIN)
    assert len(want ^ plain) >= 5, len(want ^ plain)
    for mode in modes:
        sim = rheosim.Simulation(_scene(kind, **MODES[mode]), state=st)
        assert (sim.sort != "none") == (mode == "sorted") and not sim.parallel
        assert sim.near_list == (mode == "near")
        sim.run(steps=1)
        assert _listed_pairs(sim) == want, mode


@pytest.mark.parametrize("run, word", [({"sort": "cell"}, "run.sort"), ({"loop": "parallel", "threads": 2}, "parallel")])
def test_modes_that_need_cell_images_refuse_the_y_shifted_cell(toys, run, word):
    st = toy_state(toys, "toy_yshift")
    with pytest.raises((SpecError, ValueError)) as err:
        rheosim.Simulation(_scene("toy_yshift", **run), state=st)
    assert "toy_yshift" in str(err.value) and "cell_images = False" in str(err.value), str(err.value)


def test_auto_modes_leave_the_y_shifted_cell_unsorted_and_serial(toys):
    sim = rheosim.Simulation(_scene("toy_yshift", sort="auto", loop="auto"), state=toy_state(toys, "toy_yshift"))
    assert sim.sort == "none" and not sim.parallel


def test_images_declared_wrongly_are_refused_before_anything_runs(toys):
    with pytest.raises(SpecError, match="toy_misdeclared.*cell_images = False"):
        rheosim.Simulation(_scene("toy_misdeclared"), state=toy_state(toys, "toy_yshift"))


def test_the_first_forces_use_the_boundarys_images(toys):
    """Simulation.forces (outside the loop, rheosim.geometry.pair_lists) against a direct pair sum under the toy's
    images: each disk's harmonic force k (d_ij - r) r_hat over its overlapping pairs."""
    st = toy_state(toys, "toy_yshift")
    st.positions[1] = st.positions[0] + [0.9, 0.0]  # one overlapping pair (may cross the shifted edge below)
    st.positions[2] = [0.5 * L - 0.2, 0.3]
    st.positions[3] = toys.yshift_wrap(0.5 * L + 0.5, 0.3, L, L, 0.0)  # its neighbour across x (shifted in y)
    sim = rheosim.Simulation(_scene("toy_yshift"), state=st)
    f = sim.forces()
    want = np.zeros((N, 2))
    for i, j in reference(toys.yshift_minimum_image, st, 0.0):
        dx, dy = toys.yshift_minimum_image(*(st.positions[i] - st.positions[j]), L, L, 0.0)
        r = math.hypot(dx, dy)
        fij = 1000.0 * (0.5 * (st.diameters[i] + st.diameters[j]) - r) / r * np.array([dx, dy])
        want[i] += fij
        want[j] -= fij
    assert np.abs(want[3]).max() > 10  # the pair across the shifted edge is found and pushes
    assert np.allclose(f, want, rtol=1e-12, atol=1e-9)


def test_the_cuda_backend_takes_the_images_from_the_boundary_too():
    """In the CUDA simulator (tests/gpu_checks/images.py, a subprocess): the large path's device cell
    list holds exactly the reference pairs of the tilted cell; the one-block path runs both toys as
    the CPU loop does (20 steps from a state with one overlapping pair across the shifted edge,
    which opens: measured 1.0 -> 1.19 and 1.27, positions equal to the CPU's); the large path
    refuses the y-shifted cell, naming it."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("numba.cuda")
    script = Path(__file__).parent / "gpu_checks" / "images.py"
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600,
                          env={**os.environ, "NUMBA_ENABLE_CUDASIM": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    assert r["large_list"]["large"] == "LargeLoop" and r["large_list"]["same"], r
    for kind, got in r["one_block"].items():
        assert got["path"] == "GpuLoop" and got["pos"] <= 1e-12, (kind, got)
        gap0, gap = got["pair_opened"]
        assert gap > gap0 + 0.1, (kind, got)  # the contact across the shifted edge pushed
    assert "toy_yshift" in r["large_refusal"] and "cell_images = False" in r["large_refusal"], r
