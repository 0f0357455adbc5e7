"""The equilibrium equation of state of Brownian harmonic disks against SHY (docs/validation.md).

Exact limits of framework/analysis/equation_of_state.py (moments, the mixture's second virial
coefficient, the monodisperse limit, the Barker-Henderson shift), a short run at phi = 0.3 in CI,
and the long protocol of docs/examples/make_validation_eos.py (slow, RHEOSIM_FULL=1).
"""
from __future__ import annotations

import importlib.util
import math
import os
from pathlib import Path

import numpy as np
import pytest

from rheosim.analysis import equation_of_state as eos
from rheosim.geometry.packing import periodic_packing

FULL = os.environ.get("RHEOSIM_FULL") == "1"
DRIVER = Path(__file__).resolve().parents[1] / "docs" / "examples" / "make_validation_eos.py"


def _driver():
    spec = importlib.util.spec_from_file_location("make_validation_eos", DRIVER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_uniform_moments_exact_and_against_a_built_packing():
    m = eos.uniform_moments(0.5, 1.5)
    assert m["m1"] == pytest.approx(1.0, rel=1e-15)
    assert m["m2"] == pytest.approx(13 / 12, rel=1e-15)
    assert m["m3"] == pytest.approx(5 / 4, rel=1e-15)
    assert m["ratio"] == pytest.approx(12 / 13, rel=1e-15)
    assert eos.uniform_moments(0.8, 0.8)["ratio"] == pytest.approx(1.0)
    # the sample moments of a real packing scatter around them by their standard errors
    p = periodic_packing(2000, 0.3, seed=4)
    s = eos.sample_moments(p.diameters)
    n = p.diameters.size
    var = {1: m["m2"] - 1.0, 2: (1.5**5 - 0.5**5) / 5 - m["m2"] ** 2, 3: (1.5**7 - 0.5**7) / 7 - m["m3"] ** 2}
    for k in (1, 2, 3):
        assert abs(s[f"m{k}"] - m[f"m{k}"]) < 4 * math.sqrt(var[k] / n), (k, s, m)
    assert s["ratio"] != m["ratio"]  # a finite sample is its own mixture: compare with its moments
    with pytest.raises(ValueError, match="d_min"):
        eos.uniform_moments(1.5, 0.5)
    with pytest.raises(ValueError, match="diameters"):
        eos.sample_moments([1.0, -1.0])


def test_mixture_second_virial_coefficient_is_exact():
    """(Z - 1)/eta -> b2 = 1 + m1^2/m2, the exact B2 = (pi/2) sum x_i x_j sigma_ij^2 of the mixture."""
    rng = np.random.default_rng(3)
    d = rng.uniform(0.5, 1.5, 300)
    m = eos.sample_moments(d)
    sij = 0.5 * (d[:, None] + d[None, :])
    b2_direct = (math.pi / 2) * np.mean(sij**2) * 4 / (math.pi * m["m2"])  # rho B2/eta, rho = 4 eta/(pi m2)
    assert eos.b2_mixture(m["m1"], m["m2"]) == pytest.approx(b2_direct, rel=1e-12)
    for z_one in (eos.z_henderson, eos.z_shy_one):
        slopes = [(eos.z_mixture(eta, m["m1"], m["m2"], z_one) - 1) / eta for eta in (1e-3, 1e-4)]
        # O(eta) remainder: the gap to b2 shrinks tenfold with eta
        gaps = [s - b2_direct for s in slopes]
        assert abs(gaps[1]) < 1e-3 and abs(gaps[0] / gaps[1] - 10) < 0.1, gaps
    # an equal-size "mixture" has b2 = 2 (the one-component disk value)
    assert eos.b2_mixture(1.0, 1.0) == 2.0


def test_monodisperse_limit_and_one_component_virials():
    eta = np.linspace(0.01, 0.75, 40)
    for z_one in (eos.z_henderson, eos.z_shy_one):
        np.testing.assert_allclose(eos.z_mixture(eta, 1.3, 1.3**2, z_one), z_one(eta), rtol=1e-13)
    # Henderson: b2 = 2, b3 = 25/8 (exact 3.1280); SHY-1995: b3 = 4 - (2 eta_max - 1)/eta_max^2
    h = 1e-3
    for z_one, b3 in ((eos.z_henderson, 25 / 8), (eos.z_shy_one, 4 - (2 * eos.ETA_MAX - 1) / eos.ETA_MAX**2)):
        assert (z_one(h) - 1 - 2 * h) / h**2 == pytest.approx(b3, rel=3e-3)
    assert eos.z_shy_one(eos.ETA_MAX * (1 - 1e-9)) > 1e8  # diverges at close packing
    # Kolafa-Rottner: the exact b2 ... b5 of hard disks (Clisby & McCoy 2006: B_k/B_2^(k-1) 2^(k-1))
    exact = [2.0, 16 / 3 - 4 * math.sqrt(3) / math.pi, 0.53223180 * 8, 0.33355604 * 16]
    eta = np.array([2e-3, 1e-3])
    z = eos.z_kolafa_rottner(eta)
    rest = z - 1 - sum(b * eta ** (k + 1) for k, b in enumerate(exact))
    assert np.all(np.abs(rest) < 2 * 6.3630 * eta**5), rest  # what is left is the b6 term
    # and their Table 1 value at rho d^2 = 0.4 (Z = 2.1514393), where Henderson is 0.04 % above it
    assert eos.z_kolafa_rottner(math.pi / 4 * 0.4) == pytest.approx(2.1514393, abs=2e-5)
    assert eos.z_henderson(math.pi / 4 * 0.4) / 2.1514393 - 1 == pytest.approx(3.6e-4, abs=0.5e-4)
    with pytest.raises(ValueError, match="Kolafa-Rottner"):
        eos.z_kolafa_rottner(0.7)
    with pytest.raises(ValueError, match="eta"):
        eos.z_henderson(1.0)
    with pytest.raises(ValueError, match="m1, m2"):
        eos.z_mixture(0.3, 1.0, 0.5)


def test_barker_henderson_shift_and_soft_limit():
    kn = 1e4
    r = np.linspace(0.0, 1.0, 400_001)
    boltz = np.exp(-kn * (1.0 - r) ** 2 / 2)
    integral = float(np.sum(0.5 * (boltz[1:] + boltz[:-1]) * np.diff(r)))  # trapezoid rule
    assert integral == pytest.approx(eos.bh_shift(kn), rel=1e-6)
    m = eos.uniform_moments()
    hard = eos.z_mixture(0.6, m["m1"], m["m2"])
    softs = [eos.soft_z(0.6, m["m1"], m["m2"], k) for k in (1e4, 1e6, 1e12)]
    assert softs[0] < softs[1] < softs[2] < hard and softs[2] == pytest.approx(hard, rel=1e-5)
    # the deficit is linear in (kT/k_n)^(1/2) to leading order
    d1, d2 = (hard - eos.soft_z(0.6, m["m1"], m["m2"], k) for k in (1e8, 1e10))
    assert d1 / d2 == pytest.approx(10.0, rel=1e-3)


def test_fit_hard_limit_recovers_a_line():
    kn = np.array([1e4, 1e5, 1e6])
    z = 5.0 - 40.0 / np.sqrt(kn)
    fit = eos.fit_hard_limit(kn, z, np.full(3, 0.01))
    assert fit["Z_hard"] == pytest.approx(5.0, rel=1e-12) and fit["slope"] == pytest.approx(40.0, rel=1e-10)
    assert fit["chi2"] < 1e-12 and fit["dof"] == 1
    # two points, errors 0.01 each: sigma(Z_hard)^2 = (x1^2 + x2^2) 0.01^2/(x1 - x2)^2
    x1, x2 = 1e-2, 10**-2.5
    two = eos.fit_hard_limit(kn[:2], z[:2], [0.01, 0.01])
    assert two["Z_hard_err"] == pytest.approx(0.01 * math.hypot(x1, x2) / (x1 - x2), rel=1e-10)
    with pytest.raises(ValueError, match="kn"):
        eos.fit_hard_limit([1e5], [1.0], [0.1])


def test_short_equation_of_state_at_phi_0_3():
    """N = 300 Brownian disks at phi = 0.3, k_n = 1e4: Z against SHY (Kolafa-Rottner Z_s) at
    Barker-Henderson diameters.

    Tolerance: 4 standard errors of the run plus 1.5 % of Z for the model (the EOS's accuracy,
    second-order softness, finite N, the dt bias; docs/validation.md). A noise amplitude 10 %
    off changes kT by 21 %, and Z - 1 (about 1 here) with it: a shift of ~0.2 against a
    tolerance of ~0.08."""
    drv = _driver()
    phi, kn = 0.3, 1e4
    _, sim = drv.run_point(None, phi, kn, 10.0, reeq=0.0, n=300, seed=11)  # relax the fresh packing
    res, sim = drv.run_point(sim.state.copy(), phi, kn, 40.0, reeq=0.0, n=300, seed=11)
    m = eos.sample_moments(sim.state.diameters)
    expected = eos.soft_z(phi, m["m1"], m["m2"], kn, z_one=eos.z_kolafa_rottner)
    tol = 4 * res["Z_err"] + 0.015 * expected
    assert res["method"] == "blocking", res["method"]
    assert res["Z_err"] < 0.02, res
    assert abs(res["Z"] - expected) < tol, (res["Z"], res["Z_err"], expected)
    assert abs(res["halves_sigma"]) < 4, res  # no drift between the halves
    # the softness is resolved: the hard-disk value is excluded
    assert res["Z"] < eos.z_mixture(phi, m["m1"], m["m2"]) - 2 * res["Z_err"]
    # Z's contact part is the 2-D virial (1/2A) sum_pairs f r: the observer's tensor, by brute force
    st = sim.state
    x = st.positions
    dx = x[:, None, :] - x[None, :, :]
    dx[..., 0] -= st.Lx * np.round(dx[..., 0] / st.Lx)
    dx[..., 1] -= st.Ly * np.round(dx[..., 1] / st.Ly)  # unsheared: no Lees-Edwards offset
    r = np.sqrt((dx**2).sum(-1))
    dij = 0.5 * (st.diameters[:, None] + st.diameters[None, :])
    f = np.where((r < dij) & (r > 0), kn * (dij - r), 0.0)
    p_virial = 0.25 * np.sum(f * r) / (st.Lx * st.Ly)  # 1/2 for i<j, 1/2 for the trace over d = 2
    assert 0.5 * np.trace(sim.stress()) == pytest.approx(p_virial, rel=1e-9)
    assert p_virial > 0


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1")
def test_long_equation_of_state_protocol(tmp_path):
    """The protocol of docs/validation.md (~45 min on one core): at each phi the hard limit, by a
    straight line in (kT/k_n)^(1/2) through k_n = 1e5 and 1e6, agrees with SHY within 3 of its
    standard errors plus the reference's own allowance (EOS_ALLOWANCE: Henderson's Z_s against
    simulation); every run is free of drift (halves and block trend within 4 sigma)."""
    drv = _driver()
    out = tmp_path / "validation_eos.json"
    drv.run(out)
    an = drv.report(out, tmp_path / "validation_eos.png")
    assert len(an["phis"]) == len(drv.PROTOCOL)
    for phi, r in an["phis"].items():
        h = r["hard"]
        if float(phi) in drv.EOS_OPEN:  # reported, neither passed nor failed (docs/validation.md)
            print(f"phi = {phi}: open ({drv.EOS_OPEN[float(phi)]}): Z_hard {h['Z_hard']} vs SHY {r['Z_shy']}")
            continue
        allowance = drv.EOS_ALLOWANCE[float(phi)] * r["Z_shy"]
        assert abs(h["Z_hard"] - r["Z_shy"]) < 3 * h["Z_hard_err"] + allowance, (phi, h, r["Z_shy"])
        for q in r["points"]:
            assert abs(q["halves_sigma"]) < 4 and abs(q["trend_sigma"]) < 4, (phi, q)
    for c in an["dt_checks"]:
        assert abs(c["diff"]) < 4 * c["diff_err"] + 0.01 * c["Z_default"], c


def test_contact_pressure_is_the_second_virial_term_at_low_density():
    """contact_pressure = rho kT (Z - 1) with rho = 4 eta/(pi m2): at eta -> 0 it is rho kT b2 eta
    with the exact mixture b2 = 1 + m1^2/m2 (the default sizes: m1 = 1, m2 = 13/12)."""
    from rheosim.analysis.equation_of_state import b2_mixture, contact_pressure, uniform_moments
    m = uniform_moments()
    eta = 1e-5
    rho = 4 * eta / (math.pi * m["m2"])
    assert float(contact_pressure(eta, m["m1"], m["m2"])) == pytest.approx(rho * b2_mixture(m["m1"], m["m2"]) * eta, rel=1e-4)
