"""Shared fixtures: small scenes built like HOOMD's snapshot factories.

The suite's parallel loops wait passively (``OMP_WAIT_POLICY=PASSIVE`` for Numba's OpenMP layer,
set here unless the environment sets it): with xdist workers sharing the cores, spinning threads
took the cores from the other workers. With two competing processes on 2 cores, the two CI
parallel tests took 10.7 s instead of 19.1 s (warm cache). Results do not depend on it (the
parallel loop is bit for bit the same for every thread count, tested).
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from rheosim.core.state import State  # noqa: E402


def scene(potentials, *, n=2, phi=0.5, kT=1.0, Pe=None, shear_rate=None, noise=False,
          boundary=None, observers=None, steps=100, integrator=None, **run):
    """A scene dict (the TOML shape) with sensible defaults for tests."""
    system = {"n": n, "phi": phi, "kT": kT, "seed": 7}
    if Pe is None and shear_rate is None:
        Pe = 0.0
    if Pe is not None:
        system["Pe"] = Pe
    else:
        system["shear_rate"] = shear_rate
    d = {"system": system, "potentials": potentials,
         "observers": observers if observers is not None else [{"kind": "stress", "every": 1}],
         "run": {"steps": steps, **run}}
    if noise:
        d["noise"] = {"kind": "brownian"}
    if boundary is not None:
        d["boundary"] = boundary
    if integrator is not None:
        d["integrator"] = integrator
    return d


def snapshot(positions, diameters, L=10.0, Ly=None, strain=0.0, wall=None):
    """A State from explicit positions (y from the mid-plane) in an L x Ly cell."""
    Ly = L if Ly is None else Ly
    offset = (strain * Ly + 0.5 * L) % L - 0.5 * L
    return State(positions=np.asarray(positions, float), diameters=np.asarray(diameters, float),
                 Lx=L, Ly=Ly, wall=wall, strain=strain, offset=offset)


@pytest.fixture
def make_scene():
    return scene


@pytest.fixture
def make_snapshot():
    return snapshot


def le_pair_path(sim, steps, y0):
    """Run ``sim`` one step at a time and return the path of disk 0 relative to disk 1 (the
    Lees-Edwards minimum image with each step's own offset), shape (steps, 2) [d], and whether
    disk 0, started at height y0 > 0, crossed the boundary y = Ly/2 (its wrapped y turned negative)."""
    L, Ly = sim.state.Lx, sim.state.Ly
    out, wrapped = [], False
    for _ in range(steps):
        sim.run(steps=1)
        p = sim.state.positions
        wrapped |= bool(p[0, 1] < 0 < y0)
        dx, dy = p[0] - p[1]
        if dy > 0.5 * Ly:
            dy -= Ly
            dx -= sim.state.offset
        elif dy < -0.5 * Ly:
            dy += Ly
            dx += sim.state.offset
        dx -= L * np.round(dx / L)
        out.append((dx, dy))
    return np.array(out), wrapped


@pytest.fixture
def pair_path():
    return le_pair_path


# A zero-rest-length spring within a cut-off, as the source of a third-party potential plugin:
# the generated loop imports its kernel by module and name, so the tests write it to a module.
SPRING_PLUGIN = '''
from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.core.components import Potential
from rheosim.core.registry import register


@njit
def spring_force(r, dij, p):
    """Repulsive magnitude -(k + c r^2) r for r < d_ij + cutoff: the pair force on i is
    -(k + c r^2) (r_i - r_j), linear for c = 0. p = (k, c, cutoff)."""
    if r < dij + p[2]:
        return -(p[0] + p[1] * r * r) * r
    return 0.0


@register
class CLASS_NAME(Potential):
    """Zero-rest-length spring within a cut-off."""

    kind: Literal["KIND"] = "KIND"
    k: float = Field(1.0, gt=0)
    c: float = Field(0.0, ge=0)
    cutoff: float = Field(0.2, gt=0)
    kernel = spring_force

    def parameters(self, ctx):
        return (float(self.k), float(self.c), float(self.cutoff))

    def reach(self, ctx):
        return float(self.cutoff)

    def stiffness(self, ctx):
        return float(self.k) + 3.0 * float(self.c) * float(self.cutoff) ** 2
'''


@pytest.fixture(scope="session")
def spring_plugin():
    """spring_plugin(kind, class_name): the source of the spring potential plugin under that name."""
    return lambda kind, cls: SPRING_PLUGIN.replace("KIND", kind).replace("CLASS_NAME", cls)


@pytest.fixture(scope="session")
def sheared_pair():
    """sheared_pair(k, c, gdot, zeta, T): the exact motion of two tiny disks joined by the spring
    plugin (force -(k + c r^2) q on each, q = r_0 - r_1) under shear gamma_dot, for the
    deterministic order tests. Returns (exact, separation): exact(q0) is q(T) from a tight ODE
    solution of dq/dt = gamma_dot q_y e_x - (2/zeta)(k + c |q|^2) q; separation(sim) is the
    simulated q, minimum image across the Lees-Edwards boundary."""
    from scipy.integrate import solve_ivp

    def make(k, c, gdot, zeta, T):
        def rhs(t, q):
            g = 2.0 * (k + c * (q[0] ** 2 + q[1] ** 2)) / zeta
            return [gdot * q[1] - g * q[0], -g * q[1]]

        def exact(q0):
            return solve_ivp(rhs, (0.0, T), q0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]

        def separation(sim):
            (dx, dy), L, offset = sim.positions[0] - sim.positions[1], sim.state.Ly, sim.state.offset
            if dy > L / 2:
                dy, dx = dy - L, dx - offset
            elif dy < -L / 2:
                dy, dx = dy + L, dx + offset
            return np.array([dx - sim.state.Lx * round(dx / sim.state.Lx), dy])

        return exact, separation

    return make


@pytest.fixture(scope="session")
def toy_plugin_module():
    """toy_plugin_module(tmp_dir, module_name, source, registered): a context manager that writes
    ``source`` as an importable module, imports it (its @register components join the registry),
    yields it, and afterwards removes it and the components ``registered`` lists as
    (kind, name) pairs, so that later tests see the registry as it was."""
    import contextlib
    import importlib
    import sys

    from rheosim.core import registry
    from rheosim.scene.specs import scene_model

    @contextlib.contextmanager
    def make(tmp_dir, module_name: str, source: str, registered):
        (tmp_dir / f"{module_name}.py").write_text(source)
        sys.path.insert(0, str(tmp_dir))
        scene_model.cache_clear()
        try:
            yield importlib.import_module(module_name)
        finally:
            sys.path.remove(str(tmp_dir))
            for kind, name in registered:
                registry._registry[kind].pop(name, None)
                registry._origin.pop((kind, name), None)
            sys.modules.pop(module_name, None)
            scene_model.cache_clear()

    return make


# The files that take longest on a cold kernel cache (seconds on 2 cores, --durations, 2026-12-23),
# collected first so that xdist's per-file scheduler (--dist loadfile) starts them first and the
# short files fill the gaps at the end, instead of one long file starting last.
LONG_FILES = ("test_golden.py", "test_exit_codes.py", "test_stability.py", "test_checkpoint.py",
              "test_gpu_large.py", "test_sweep.py", "test_recipes.py", "test_gpu.py", "test_boundary_images.py",
              "test_parallel.py", "test_integrators.py", "test_error_coverage.py", "test_adaptive.py",
              "test_pressure_walls.py", "test_third_party.py", "test_dumbbells.py", "test_hard_disks.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FILES)))  # stable: order within a file kept
