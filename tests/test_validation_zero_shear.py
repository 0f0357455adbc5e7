"""The zero-shear pressure of Fig. 5 (docs/validation.md, "The zero-shear pressure of Fig. 5"): a
short form in CI, the recorded protocol of docs/examples/make_validation_zero_shear.py, and its
rerun (slow; RHEOSIM_FULL=1).
"""
from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

FULL = os.environ.get("RHEOSIM_FULL") == "1"
ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"
RECORD = ROOT / "docs" / "validation_zero_shear.json"


def _driver():
    sys.path.insert(0, str(EXAMPLES))  # it imports the equation-of-state and eps_c drivers
    try:
        spec = importlib.util.spec_from_file_location("make_validation_zero_shear", EXAMPLES / "make_validation_zero_shear.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(EXAMPLES))
    return mod


def test_the_fluid_equation_of_state_does_not_diverge_near_0_85():
    """The hard-disk fluid (SHY mixture for the default sizes) fitted with the paper's inset law
    A (phi_J - phi)^-2 over phi = 0.60-0.82 puts phi_J at 0.926 (SHY's own Z_s, diverging at
    hexagonal close packing) or 0.942 (Henderson's): a fluid equation of state read through that
    law cannot give the paper's 0.85."""
    drv = _driver()
    fits = drv.analyse({"points": {}})["fits"]
    phis = sorted(f["phi_J"] for f in fits.values())
    assert phis[0] == pytest.approx(0.926, abs=0.003) and phis[1] == pytest.approx(0.942, abs=0.003)


def test_short_unsheared_pressure_follows_the_fluid():
    """N = 100 at phi = 0.76, k_n = 1e5 kT/d^2, from a fresh packing, 1 + 1 tau_B: the contact
    pressure of the second tau_B lies within 3 of its standard errors of the SHY fluid at the
    Barker-Henderson diameters of that k_n (Henderson's Z_s), an error resolved to better than
    2 % (measured: +1.3 %, +1.0 sigma; the 8 % band this replaced was 6 sigma wide). The long
    protocol (N = 256, up to 10 tau_B) finds the same up to phi = 0.79 (docs/validation.md)."""
    drv = _driver()
    res = drv.run_unsheared(0.76, n=100, time_tau=2.0)
    last = res["windows"][-1]
    ref = drv.shy_pressure(0.76, res["m1"], res["m2"], res["kn"])
    assert last["P_err"] < 0.02 * last["P"], last
    assert abs(last["P"] - ref) < 3 * last["P_err"], (last, ref)


def _check_verdict(an: dict) -> None:
    """The numbers docs/validation.md quotes from the recorded protocol."""
    rest = {round(q["phi"], 2): q for q in an["unsheared"]}
    shear = {round(q["phi"], 2): q for q in an["sheared"]}
    assert set(rest) == {0.70, 0.73, 0.76, 0.79, 0.82} and set(shear) == {0.60, 0.67, 0.73, 0.76, 0.79, 0.82}
    # unsheared: within 6 % of the SHY fluid at the Barker-Henderson diameters up to phi = 0.79
    # (measured 0.952-1.015), at 0.82 more than 25 % above it (1.338) without ageing over the
    # last two windows (1-3 and 3-10 tau_B: -0.2 sigma)
    for phi in (0.70, 0.73, 0.76, 0.79):
        assert abs(rest[phi]["P"] / rest[phi]["shy_soft"] - 1) < 0.06, rest[phi]
    assert rest[0.82]["P"] > 1.25 * rest[0.82]["shy_soft"] and abs(rest[0.82]["drift_sigma"]) < 2
    # sheared at Pe = 0.01: above the unsheared pressure from phi = 0.79 (+29 %, +61 %), and its
    # dense part (phi >= 0.73) diverging at phi_J = 0.856 +- 0.008 with beta = 1.35 +- 0.15
    for phi in (0.79, 0.82):
        assert shear[phi]["P"] > 1.2 * rest[phi]["P"], (phi, shear[phi], rest[phi])
    f = an["fits"]["sheared, Pe = 0.01, phi >= 0.73, beta free"]
    assert 0.84 < f["phi_J"] < 0.87 and 1.0 < f["beta"] < 1.7, f
    # the fluid-like unsheared points, read through the paper's law, give the fluid's phi_J
    assert an["fits"]["unsheared P0, last window, phi <= 0.79"]["phi_J"] > 0.92


def test_record_regression_the_analysis_of_the_fixed_record_gives_its_verdict():
    """A regression test of the analysis on a fixed record, not a physics check: the analysis of
    docs/validation_zero_shear.json gives the verdict of docs/validation.md (cheap: it reads the
    record; the long form below replicates it on another seed)."""
    drv = _driver()
    _check_verdict(drv.analyse(json.loads(RECORD.read_text())))


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1 (about 40 min of one core)")
def test_long_protocol_rerun(tmp_path):
    drv = _driver()
    out = tmp_path / "zero_shear.json"
    drv.run(out, seed=drv.SEED + 1)  # another seed: a replication, not a replay of the record
    _check_verdict(drv.analyse(json.loads(out.read_text())))


def _zero_shear_scene(mode: str, system: str, phi: float) -> dict:
    import copy

    from rheosim.recipes import fig5
    from rheosim.scene.sweep import expand

    pts = [p for p in expand(fig5.zero_shear(mode)) if p.coords["system"] == system and p.coords["phi"] == phi]
    assert len(pts) == 1
    return copy.deepcopy(pts[0].scene)


def test_full_modes_zero_shear_dt_keeps_the_bridge_where_it_was_measured_exact():
    """Fig. 5's full-mode Brownian zero-shear points are hard disks under heyes_melrose_bridge at
    one dt for every phi. Their x = D_rel dt (P/(n kT))^2 (D_rel = 2 kT/zeta, zeta = 3 pi/(1 - phi)
    the recipe's drag; P the soft P0 of shared.P_ZERO_SHEAR raised by 10 % for the rigid limit) stays
    below 0.03, under the x = 0.043 at which the bridge's equation of state at rest was measured
    within 0.06 % of the Monte Carlo (docs/hard_disk_bridge.json: phi = 0.75, dt = 1e-4 at drag 1;
    a bias was resolved only from x = 0.17 on, -0.9 %). Largest here: 0.025 at phi = 0.82."""
    import math

    from rheosim.analysis.equation_of_state import uniform_moments
    from rheosim.recipes import fig5, shared

    m2 = uniform_moments()["m2"]
    record = json.loads((ROOT / "docs" / "hard_disk_bridge.json").read_text())["eos"]["0.75"]
    run = next(r for r in record["runs"] if r["dt"] == 1e-4)
    x_ref = 2.0 * 1e-4 * (run["Z"] - 1) ** 2  # drag 1: D_rel = 2
    assert abs(run["Z"] / record["mc"]["Z"] - 1) < 0.002 and x_ref == pytest.approx(0.043, abs=0.002), run
    for phi in fig5.MODES["full"]["phi_zero"]:
        scene = _zero_shear_scene("full", "brownian", phi)
        assert scene["integrator"]["kind"] == "heyes_melrose_bridge" and scene["potentials"] == [{"kind": "hard_core"}]
        p0 = 1.1 * math.exp(float(np.interp(phi, sorted(shared.P_ZERO_SHEAR),
                                            [math.log(shared.P_ZERO_SHEAR[k]) for k in sorted(shared.P_ZERO_SHEAR)])))
        n = 4 * phi / (math.pi * m2)
        x = 2.0 * (1 - phi) / (3 * math.pi) * scene["integrator"]["dt"] * (p0 / n) ** 2
        assert x < 0.03, (phi, x)


def test_full_modes_zero_shear_brownian_scene_gives_the_monte_carlo_pressure():
    """The full mode's Brownian zero-shear scene (hard disks, the bridge at its dt, the recipe's
    drag) at phi = 0.6 with N = 400 and seed 11 (the Monte Carlo's packing size): Z = 1 + P A/(N kT)
    against the NVT Monte Carlo of the same mixture, Z = 6.1415 +- 0.0146
    (docs/hard_disk_bridge.json), within 3 combined standard errors, the run's error below 1.2 %.
    About 10 s. It checks the scene (its drag, units and pressure) against an exact result; its
    x = 6e-4 is too small to show a dt bias, which the test above bounds at every phi. (phi = 0.75,
    which has a Monte Carlo too, needs a far longer equilibration at the recipe's drag: after 10
    time units it is still 3 % high.)"""

    import rheosim

    scene = _zero_shear_scene("full", "brownian", 0.6)
    dt = scene["integrator"]["dt"]
    scene["system"].update(n=400, seed=11)
    scene["run"].update(equilibration_steps=int(10 / dt), steps=int(60 / dt))
    sim = rheosim.Simulation(scene)
    sim.run_scene()
    ds = rheosim.results_dataset(sim)
    scale = sim.state.Lx * sim.state.Ly / 400  # A/(N kT), kT = 1
    z, z_err = 1 + float(ds.P.squeeze()) * scale, float(ds.P_err.squeeze()) * scale
    mc = json.loads((ROOT / "docs" / "hard_disk_bridge.json").read_text())["eos"]["0.6"]["mc"]
    assert z_err / (z - 1) < 0.012, (z, z_err)
    assert abs(z - mc["Z"]) < 3 * np.hypot(z_err, mc["Z_err"]), (z, z_err, mc)


def test_full_modes_zero_shear_analogue_at_its_limit_is_the_stiff_soft_one():
    """The full mode's analogue zero-shear scene (entropic_log's generalized_limit form, adaptive
    Heun) against the same scene with soft contacts at k_n = 1e6 kT/d^2 (the former full mode's,
    generalized_entropic under Euler-Maruyama at 0.05 zeta/k_n): N = 100 at phi = 0.73 from the
    same seed (the limit form first opens the packing's contacts), 3 time units discarded and 5
    averaged, agree within 3 combined standard errors (measured: 12.17 +- 0.35 against
    11.91 +- 0.33; the limit's run took 0.5 s of CPU, the soft one 10 s, on a loaded core)."""
    import rheosim

    out = {}
    for form in ("limit", "soft"):
        scene = _zero_shear_scene("full", "analogue", 0.73)
        scene["system"]["n"] = 100
        if form == "soft":
            scene["potentials"] = [{"kind": "generalized_entropic", "kn": 1.0e6, "eps_c": scene["potentials"][0]["eps_c"]}]
            scene["integrator"] = {"kind": "euler_maruyama", "dt_fraction": 0.05}
        dt = rheosim.Simulation(scene).dt
        scene["run"].update(equilibration_steps=int(3 / dt), steps=int(5 / dt))
        sim = rheosim.Simulation(scene)
        sim.run_scene()
        ds = rheosim.results_dataset(sim)
        out[form] = float(ds.P.squeeze()), float(ds.P_err.squeeze())
    (a, ea), (b, eb) = out["limit"], out["soft"]
    assert abs(a - b) < 3 * np.hypot(ea, eb), out
    assert ea / a < 0.05 and eb / b < 0.05, out
