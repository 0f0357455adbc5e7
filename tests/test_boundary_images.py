"""The boundary owns its geometry (issue 20, item 3): the neighbour lists take the images from the
boundary, proved from outside with two third-party toy boundaries whose images differ from
Lees-Edwards:

* ``toy_tilted``: a static oblique cell, the image above shifted by 0.3 Lx along x whatever the
  box offset (cell_images: the cell lists follow it through its image_shift);
* ``toy_yshift``: the image to the right shifted by 0.25 Ly along y (cell_images = False: its
  pairs are found by testing all of them with its own minimum image).

On every mode that accepts each (serial, sorted, near list, the parallel loop's threaded builders;
on the CUDA backend the large path's device cell list and the one-block path), the list the loop built holds exactly the pairs
of an O(N^2) reference written here with the toy's own minimum image (the one-block path: the
CPU loop's trajectory); the modes that cannot follow the y-shifted images refuse it, naming it; and a boundary whose
declared images disagree with its minimum image is refused before anything runs."""
from __future__ import annotations

import math

import numpy as np
import pytest

import rheosim
from rheosim.scene.specs import SpecError
from rheosim.core.state import State

TOYS = '''
import math
from typing import Literal

from numba import njit

from rheosim.core.components import Boundary
from rheosim.core.registry import register

TILT = 0.3    # the image above sits TILT Lx further along x
SHIFT = 0.25  # the image to the right sits SHIFT Ly further along y


@njit
def tilted_shift(Lx, Ly, offset):
    s = offset + TILT * Lx
    return s - Lx * math.floor(s / Lx + 0.5)


@njit
def tilted_minimum_image(dx, dy, Lx, Ly, offset):
    s = tilted_shift(Lx, Ly, offset)
    if dy > 0.5 * Ly:
        dy -= Ly
        dx -= s
    elif dy < -0.5 * Ly:
        dy += Ly
        dx += s
    dx -= Lx * math.floor(dx / Lx + 0.5)
    return dx, dy


@njit
def tilted_wrap(x, y, Lx, Ly, offset):
    s = tilted_shift(Lx, Ly, offset)
    if y >= 0.5 * Ly:
        y -= Ly
        x -= s
    elif y < -0.5 * Ly:
        y += Ly
        x += s
    x -= Lx * math.floor(x / Lx + 0.5)
    if x >= 0.5 * Lx:
        x -= Lx
    return x, y


@njit
def yshift_minimum_image(dx, dy, Lx, Ly, offset):
    s = SHIFT * Ly
    if dx > 0.5 * Lx:
        dx -= Lx
        dy -= s
    elif dx < -0.5 * Lx:
        dx += Lx
        dy += s
    dy -= Ly * math.floor(dy / Ly + 0.5)
    return dx, dy


@njit
def yshift_wrap(x, y, Lx, Ly, offset):
    s = SHIFT * Ly
    if x >= 0.5 * Lx:
        x -= Lx
        y -= s
    elif x < -0.5 * Lx:
        x += Lx
        y += s
    y -= Ly * math.floor(y / Ly + 0.5)
    if y >= 0.5 * Ly:
        y -= Ly
    return x, y


@register
class TiltedCell(Boundary):
    """A static oblique periodic cell (HOOMD's xy tilt of 0.3)."""

    kind: Literal["toy_tilted"] = "toy_tilted"
    periodic_y = True
    moves_image = False
    minimum_image = tilted_minimum_image
    wrap = tilted_wrap
    image_shift = tilted_shift


@register
class YShiftedCell(Boundary):
    """A periodic cell whose image to the right is shifted along y: not the cell lists' form."""

    kind: Literal["toy_yshift"] = "toy_yshift"
    periodic_y = True
    moves_image = False
    cell_images = False
    minimum_image = yshift_minimum_image
    wrap = yshift_wrap


@register
class MisdeclaredCell(Boundary):
    """The y-shifted images, wrongly declared as the cell lists' form."""

    kind: Literal["toy_misdeclared"] = "toy_misdeclared"
    periodic_y = True
    moves_image = False
    minimum_image = yshift_minimum_image
    wrap = yshift_wrap
'''
KINDS = [("boundary", "toy_tilted"), ("boundary", "toy_yshift"), ("boundary", "toy_misdeclared")]
N, L, SKIN = 150, 22.0, 0.3  # phi = 0.35


@pytest.fixture(scope="module")
def toys(tmp_path_factory, toy_plugin_module):
    with toy_plugin_module(tmp_path_factory.mktemp("toy_images"), "toy_images_boundaries", TOYS, KINDS) as mod:
        yield mod


def _state(mod, kind: str, seed: int = 4) -> State:
    """N disks (diameters 1-1.4) placed one by one without overlap under the toy's own images."""
    image = {"toy_tilted": mod.tilted_minimum_image, "toy_yshift": mod.yshift_minimum_image}[kind]
    rng = np.random.default_rng(seed)
    diam = rng.uniform(1.0, 1.4, N)
    pos = np.zeros((N, 2))
    k = 0
    while k < N:
        p = rng.uniform(-L / 2, L / 2, 2)
        if all(math.hypot(*image(p[0] - pos[j, 0], p[1] - pos[j, 1], L, L, 0.0)) > 0.5 * (diam[k] + diam[j])
               for j in range(k)):
            pos[k] = p
            k += 1
    return State(positions=pos, diameters=diam, Lx=L, Ly=L, wall=None, strain=0.0, offset=0.0)


def _reference(image, st: State, extra: float) -> set:
    """Every pair i < j with r_ij < d_ij + extra under ``image``, all pairs tested."""
    out = set()
    for i in range(N):
        for j in range(i + 1, N):
            dx, dy = image(st.positions[i, 0] - st.positions[j, 0], st.positions[i, 1] - st.positions[j, 1],
                           st.Lx, st.Ly, st.offset)
            if math.hypot(dx, dy) < 0.5 * (st.diameters[i] + st.diameters[j]) + extra:
                out.add((i, j))
    return out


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
    st = _state(toys, kind)
    image = {"toy_tilted": toys.tilted_minimum_image, "toy_yshift": toys.yshift_minimum_image}[kind]
    want = _reference(image, st, SKIN)
    # the images matter: the same disks under plain periodic images have other pairs
    plain = _reference(lambda dx, dy, Lx, Ly, off: (dx - Lx * round(dx / Lx), dy - Ly * round(dy / Ly)), st, SKIN)
    assert len(want ^ plain) >= 5, len(want ^ plain)
    for mode in modes:
        sim = rheosim.Simulation(_scene(kind, **MODES[mode]), state=st)
        assert (sim.sort != "none") == (mode == "sorted") and not sim.parallel
        assert sim.near_list == (mode == "near")
        sim.run(steps=1)
        assert _listed_pairs(sim) == want, mode


def test_the_threaded_builders_take_the_shift_from_the_boundary(toys):
    """The parallel loop's list builders (rheosim.geometry.neighbours_par, both stencils), given the tilted
    cell's image_shift as the loop gives it, hold the reference pairs (the parallel loop itself is
    checked bit for bit against these builders in test_parallel.py)."""
    from rheosim.geometry.neighbours_par import build_pairs_half_par, build_pairs_par

    st = _state(toys, "toy_tilted")
    want = _reference(toys.tilted_minimum_image, st, SKIN)
    shift = toys.tilted_shift(st.Lx, st.Ly, st.offset)
    for build in (build_pairs_par, build_pairs_half_par):
        start = np.zeros(N + 1, dtype=np.int64)
        nbr = np.zeros(64 * N, dtype=np.int64)
        count = build(st.positions, st.diameters, st.Lx, st.Ly, shift, True, SKIN, start, nbr)
        got = {(min(i, int(j)), max(i, int(j))) for i in range(N) for j in nbr[start[i]:start[i + 1]]}
        assert count == len(want) and got == want, build.__name__


@pytest.mark.parametrize("run, word", [({"sort": "cell"}, "run.sort"), ({"loop": "parallel", "threads": 2}, "parallel")])
def test_modes_that_need_cell_images_refuse_the_y_shifted_cell(toys, run, word):
    st = _state(toys, "toy_yshift")
    with pytest.raises((SpecError, ValueError)) as err:
        rheosim.Simulation(_scene("toy_yshift", **run), state=st)
    assert "toy_yshift" in str(err.value) and "cell_images = False" in str(err.value), str(err.value)


def test_auto_modes_leave_the_y_shifted_cell_unsorted_and_serial(toys):
    sim = rheosim.Simulation(_scene("toy_yshift", sort="auto", loop="auto"), state=_state(toys, "toy_yshift"))
    assert sim.sort == "none" and not sim.parallel


def test_images_declared_wrongly_are_refused_before_anything_runs(toys):
    with pytest.raises(SpecError, match="toy_misdeclared.*cell_images = False"):
        rheosim.Simulation(_scene("toy_misdeclared"), state=_state(toys, "toy_yshift"))


def test_the_first_forces_use_the_boundarys_images(toys):
    """Simulation.forces (outside the loop, rheosim.geometry.pair_lists) against a direct pair sum under the toy's
    images: each disk's harmonic force k (d_ij - r) r_hat over its overlapping pairs."""
    st = _state(toys, "toy_yshift")
    st.positions[1] = st.positions[0] + [0.9, 0.0]  # one overlapping pair (may cross the shifted edge below)
    st.positions[2] = [0.5 * L - 0.2, 0.3]
    st.positions[3] = toys.yshift_wrap(0.5 * L + 0.5, 0.3, L, L, 0.0)  # its neighbour across x (shifted in y)
    sim = rheosim.Simulation(_scene("toy_yshift"), state=st)
    f = sim.forces()
    want = np.zeros((N, 2))
    for i, j in _reference(toys.yshift_minimum_image, st, 0.0):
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
