"""Hookean dumbbells (potential hookean_bond): an exact viscosity for both routes (issue 22, item 1).

Ideal dumbbells, beads of drag zeta joined by zero-rest-length springs k, have the relaxation
time lambda = zeta/(4 k) and, at rest and in steady shear at any rate, eta_p = n kT lambda,
N1 = 2 n kT lambda^2 gamma_dot^2, G(t) = n kT exp(-t/lambda), so G_inf = n kT (n: dumbbells per
area; plugins/potentials/hookean_bond.py). Nothing here is fitted: the sheared stress and the
Green-Kubo integral are set against these numbers within their stated errors, and the error bars
against the scatter over seeds, both ways.

Euler-Maruyama at dt = lambda/100: the connector's stationary variance is biased by dt/(4 lambda)
= 0.25 %, far below the errors (3-5 %).
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

import rheosim
from rheosim.scene.specs import SpecError

N_BEADS = 400          # 200 dumbbells
K = 2.0                # kT/d^2
WI = 0.5               # Weissenberg number lambda gamma_dot of the sheared runs
FULL = os.environ.get("RHEOSIM_FULL") == "1"
# run lengths in lambda: the long form (RHEOSIM_FULL=1, the record in docs/validation.md) and
# the CI short form (errors about 1.6 times larger; the precision bounds below hold for both)
T_RUN = 1500.0 if FULL else 600.0      # sheared
T_GK = 3000.0 if FULL else 1200.0      # Green-Kubo at rest
T_SEED = 300.0 if FULL else 150.0      # each of the eight seeds
GK_PRECISION = 0.1 if FULL else 0.15   # the Green-Kubo eta's error, at most this fraction of eta_p


def _zeta() -> float:
    return rheosim.Simulation(_scene(0.0, 1.0, 1, steps=1)).zeta


def _scene(shear_rate: float, dt: float, seed: int, steps: int, observers=None, eq: int = 0) -> dict:
    return {"system": {"n": N_BEADS, "phi": 0.01, "kT": 1.0, "shear_rate": shear_rate, "seed": seed},
            "potentials": [{"kind": "hookean_bond", "k": K}], "noise": {"kind": "brownian"},
            "integrator": {"kind": "euler_maruyama", "dt": dt},
            # the Green-Kubo run's observer kinds, in its order: both routes run one compiled loop
            "observers": observers or [{"kind": "stress_correlation", "every": 5}, {"kind": "stress", "every": 10}],
            "run": {"equilibration_steps": eq, "steps": steps, "chunk": 50_000}}


@pytest.fixture(scope="module")
def exact():
    zeta = _zeta()
    lam = zeta / (4 * K)
    sim = rheosim.Simulation(_scene(0.0, lam / 100, 1, steps=1))
    n = (N_BEADS // 2) / (sim.state.Lx * sim.state.Ly)
    return {"lam": lam, "dt": lam / 100, "n": n, "eta": n * lam, "G": n}


def _sheared(exact, seed: int, t_run: float = T_RUN) -> dict:
    gd = WI / exact["lam"]
    steps = int(t_run * 100)
    sim = rheosim.Simulation(_scene(gd, exact["dt"], seed, steps, eq=3000)).run_scene()
    ds = rheosim.results_dataset(sim)
    return {q: (float(ds[q].values.ravel()[0]), float(ds[f"{q}_err"].values.ravel()[0])) for q in ("eta", "N1")}


def test_sheared_dumbbells_have_the_exact_viscosity_and_normal_stress(exact):
    got = _sheared(exact, seed=1)
    eta, err = got["eta"]
    assert err < 0.05 * exact["eta"]
    assert abs(eta - exact["eta"]) < 3 * err, (eta, err, exact["eta"])
    # rheosim's N1 is S_xx - S_yy of the particle-borne S (P = S_yy > 0 for repulsion), the
    # opposite sign of the rheological sigma_xx - sigma_yy = 2 n kT lambda^2 gamma_dot^2 of dumbbells
    n1, n1_err = got["N1"]
    n1_exact = -2 * exact["n"] * (WI ** 2)
    assert n1_err < 0.1 * abs(n1_exact)
    assert abs(n1 - n1_exact) < 3 * n1_err, (n1, n1_err, n1_exact)


def test_green_kubo_of_dumbbells_at_rest_is_the_exact_viscosity(exact):
    steps = int(T_GK * 100)
    obs = [{"kind": "stress_correlation", "every": 5}, {"kind": "stress", "every": 100}]
    sim = rheosim.Simulation(_scene(0.0, exact["dt"], 2, steps, observers=obs, eq=3000)).run_scene()
    ds = rheosim.results_dataset(sim)
    eta, err = float(ds.eta_gk.values.ravel()[0]), float(ds.eta_gk_err.values.ravel()[0])
    assert err < GK_PRECISION * exact["eta"]
    assert abs(eta - exact["eta"]) < 3 * err, (eta, err, exact["eta"])
    g, g_err = float(ds.G_inf.values.ravel()[0]), float(ds.G_inf_err.values.ravel()[0])
    assert abs(g - exact["G"]) < 3 * g_err + 0.01 * exact["G"], (g, g_err, exact["G"])


def test_the_viscositys_error_bar_matches_the_scatter_over_seeds(exact):
    """Eight seeds of shorter runs: the scatter of eta against the mean reported error, two-sided
    (with 8 seeds the sample standard deviation itself is uncertain by about 25 %)."""
    runs = [_sheared(exact, seed=s, t_run=T_SEED)["eta"] for s in range(10, 18)]
    values = np.array([v for v, _ in runs])
    errors = np.array([e for _, e in runs])
    ratio = values.std(ddof=1) / errors.mean()
    assert 0.5 < ratio < 1.6, (ratio, values, errors)
    assert abs(values.mean() - exact["eta"]) < 3 * values.std(ddof=1) / math.sqrt(len(values))


def test_the_stress_probe_is_the_bonds_virial_and_partners_start_side_by_side():
    """Simulation.stress() of a bonded scene is -k sum Q Q / A (Q = r_2k - r_2k+1, minimum
    image), and the bonds start 0.5 d long along x (not where the packing put the partners)."""
    sim = rheosim.Simulation(_scene(0.0, 0.01, 1, steps=10))
    st = sim.state
    q = st.positions[0::2] - st.positions[1::2]
    q[:, 0] -= st.Lx * np.round(q[:, 0] / st.Lx)
    np.testing.assert_allclose(np.abs(q[:, 0]), 0.5, rtol=1e-9)
    np.testing.assert_array_equal(q[:, 1], 0.0)
    s = sim.stress()
    np.testing.assert_allclose(s, -K * (q.T @ q) / (st.Lx * st.Ly), rtol=1e-12, atol=1e-15)
    f = sim.forces()
    np.testing.assert_allclose(f[0::2], -K * q, rtol=1e-12)      # the spring pulls each pair together
    np.testing.assert_array_equal(f[1::2], -f[0::2])              # Newton's third law


def test_bonds_run_alone_in_the_serial_loop():
    base = _scene(0.0, 0.01, 1, steps=10)
    with pytest.raises(SpecError, match="must be even"):
        rheosim.Simulation({**base, "system": {**base["system"], "n": N_BEADS + 1}})
    with pytest.raises((SpecError, ValueError), match="wall disks"):
        rheosim.Simulation({**base, "boundary": {"kind": "walls"}})
    with pytest.raises((SpecError, ValueError), match="bonded and runs alone"):
        rheosim.Simulation({**base, "potentials": base["potentials"] + [{"kind": "harmonic", "kn": 100.0}]})
    for run, words in (({"sort": "cell"}, "storage"), ({"loop": "parallel"}, "bonded"),
                       ({"near_list": "on"}, "bonded")):
        with pytest.raises((SpecError, ValueError), match=words):
            rheosim.Simulation({**base, "run": {**base["run"], **run}})
