"""Measured stability limits of the explicit step: the dt k/zeta at which a contact pair
overshoots and at which a dense packing's linear growth sets in (bisection)."""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from rheosim.runtime.simulation import Simulation, SimulationError
from rheosim.core.state import State
from rheosim.validation.fixtures import compressed_state, harmonic_hessian_lmax, scene, two_disks


# ----------------------------------------------------------------------------- bisection

def _linear_growth(state: State, kn: float, c: float, steps: int = 400, eps: float = 1e-9) -> float:
    """Growth factor of a tiny perturbation over ``steps`` Euler steps at dt = c zeta/k_n, for
    harmonic contacts in ``state`` (athermal, unsheared): > 1 means linearly unstable."""
    spec = scene([{"kind": "harmonic", "kn": kn}], n=state.n_mobile, noise=False, contacts=False,
                 integrator={"kind": "euler_maruyama", "dt_fraction": c}, max_overlap=0.9, max_step=10.0,
                 max_dt_stiffness=2.0)  # probing beyond the refusal bound on purpose
    a = Simulation(spec, state=state)
    pert = state.copy()
    rng = np.random.default_rng(0)
    pert.positions = pert.positions + eps * rng.standard_normal(pert.positions.shape)
    b = Simulation(spec, state=pert)
    try:
        a.run(steps=steps)
        b.run(steps=steps)
    except SimulationError:
        return math.inf
    d = b.positions - a.positions
    d -= np.array([state.Lx, state.Ly]) * np.round(d / np.array([state.Lx, state.Ly]))
    return float(np.abs(d).max() / eps)


def bisect(stable: Callable[[float], bool], lo: float, hi: float, tol: float = 0.005) -> float:
    """Largest c in [lo, hi] with stable(c), assuming stable(lo) and not stable(hi)."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


def pair_overshoot_limit(fixed_partner: bool = False) -> tuple[float, float]:
    """Largest dt k/zeta (bisection) at which one Euler step of an overlapping pair does not
    overshoot into a gap (the overlap shrinks monotonically); returns (measured, theory).

    Two mobile disks: the overlap obeys h' = -2 k h/zeta, so the step multiplies it by
    1 - 2c: monotone for c < 1/2, stable for c < 1. A disk against a fixed partner: 1 - c,
    monotone for c < 1 and stable for c < 2 (the textbook single-contact limit).
    """
    def ok(c):
        if fixed_partner:
            # two mobile disks, each against a glued wall disk (walls boundary, no shear)
            st = State(positions=[[0.0, -2.0 + 0.99], [0.0, 2.0 - 0.99], [0.0, -2.0], [0.0, 2.0]],
                       diameters=[1.0] * 4, Lx=10.0, Ly=4.0, wall=[0, 0, -1, 1])
            sp = scene([{"kind": "harmonic", "kn": 1e4}], n=2, noise=False, contacts=False,
                       integrator={"kind": "euler_maruyama", "dt_fraction": c}, max_overlap=0.9,
                       max_dt_stiffness=2.0)
            sp["boundary"] = {"kind": "walls"}
        else:
            st = two_disks(-0.01)
            sp = scene([{"kind": "harmonic", "kn": 1e4}], n=2, noise=False, contacts=False,
                       integrator={"kind": "euler_maruyama", "dt_fraction": c}, max_overlap=0.9,
                       max_dt_stiffness=2.0)
        sim = Simulation(sp, state=st)
        sim.run(steps=1)
        p = sim.state.positions
        r = math.hypot(*(p[0] - p[2])) if fixed_partner else math.hypot(*(p[0] - p[1]))
        return r <= 1.0 + 1e-12
    return bisect(ok, 0.01, 0.999 if fixed_partner else 0.99, tol=0.002), (1.0 if fixed_partner else 0.5)


def dense_stability_limit(n=64, kn=1e4) -> tuple[float, float]:
    """Largest dt k/zeta (bisection) at which a perturbation of a compressed packing does not grow,
    and the theory 2 k/lambda_max from the packing's Hessian."""
    st = compressed_state(n)
    lmax = harmonic_hessian_lmax(st, kn)
    measured = bisect(lambda c: _linear_growth(st, kn, c) < 1.0, 0.02, 0.99, tol=0.002)
    return measured, 2.0 * kn / lmax
