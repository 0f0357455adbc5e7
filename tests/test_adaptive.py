"""The adaptive integrator (adaptive_heun): unbiased noise under rejections, error control, chunking.

* Equilibrium: one pair in a stiff quartic well, where about a third of the attempts are
  rejected, samples the Boltzmann distribution of its distance (chi-square, KS, second moment);
  the same run that forgets a rejected attempt's noise (redraws it) is far off, so the test
  can see the bias that rejection sampling with memory removes.
* Deterministic convergence: the error of a sheared nonlinear spring falls with the tolerance;
  with a tolerance that never binds the loop is Heun's, bitwise.
* Chunk-size independence (bitwise), a neighbour-list overflow inside a macro step, the strain
  and the Lees-Edwards offset advancing by gamma_dot times the accepted sub-steps, the
  observers sampling on the macro grid, and the stop at dt_min.

The toy potentials are written to a temporary module and registered like a third-party plugin.
"""
from __future__ import annotations

import importlib
import math
import re
import sys

import numpy as np
import pytest
from scipy import integrate, stats

from rheosim.core import registry
from rheosim.runtime.simulation import Simulation, SimulationError
from rheosim.scene.specs import scene_model
from rheosim.core.state import State

TOY = '''
"""A stiff confining well and a nonlinear spring (test plugins)."""
from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.core.components import Potential
from rheosim.core.registry import register


@njit
def quartic_force(r, dij, p):
    """Repulsive magnitude -k (r - r0)^3 for r < d_ij + cutoff: U = k (r - r0)^4 / 4. p = (k, r0, cutoff)."""
    if r < dij + p[2]:
        u = r - p[1]
        return -p[0] * u * u * u
    return 0.0


@register
class ToyAdQuartic(Potential):
    kind: Literal["toy_ad_quartic"] = "toy_ad_quartic"
    k: float = Field(1.0, gt=0)
    r0: float = Field(0.5, gt=0)
    cutoff: float = Field(1.0, gt=0)
    kernel = quartic_force

    def parameters(self, ctx):
        return (float(self.k), float(self.r0), float(self.cutoff))

    def reach(self, ctx):
        return float(self.cutoff)

    def stiffness(self, ctx):
        return 3.0 * float(self.k) * float(self.cutoff) ** 2


from rheosim.plugins.integrators.adaptive_heun import AdaptiveHeun


@register
class ToyAdScaledHeun(AdaptiveHeun):
    """A third-party adaptive integrator: only its algorithm (here an error estimate four times
    Heun-Euler's); the sub-stepping loop is the framework's."""

    kind: Literal["toy_ad_scaled_heun"] = "toy_ad_scaled_heun"
    error_code = "ex = ddx - px\\ney = ddy - py\\ne2 = 4.0 * (ex * ex + ey * ey)"


@register
class ToyAdNoError(AdaptiveHeun):
    kind: Literal["toy_ad_no_error"] = "toy_ad_no_error"
    error_code = "err = abs(ddx - px)"
'''  # the nonlinear spring is conftest's spring_plugin, appended by the fixture

AD = "adaptive_heun"


@pytest.fixture(scope="module")
def toy(tmp_path_factory, spring_plugin):
    path = tmp_path_factory.mktemp("toy_adaptive")
    (path / "toy_rheosim_adaptive.py").write_text(TOY + spring_plugin("toy_ad_spring", "ToyAdSpring"))
    sys.path.insert(0, str(path))
    module = importlib.import_module("toy_rheosim_adaptive")
    yield module
    sys.path.remove(str(path))
    for kind, name in (("potential", "toy_ad_quartic"), ("potential", "toy_ad_spring"),
                       ("integrator", "toy_ad_scaled_heun"), ("integrator", "toy_ad_no_error")):
        registry._registry[kind].pop(name, None)
        registry._origin.pop((kind, name), None)
    sys.modules.pop("toy_rheosim_adaptive", None)
    scene_model.cache_clear()


# --------------------------------------------------------------------------- equilibrium
K_Q, R0, KT = 6.4e5, 0.5, 1.0         # width (4 kT/k)^(1/4) = 0.05 d; stiffness 3 k u^2 grows with the excursion u
DT_MACRO, TOL, EVERY, FRAMES = 1e-3, 1e-5, 5, 20_000


def _quartic_pair(make_scene, make_snapshot):
    """One pair (tiny disks) in the well, in a 4 d box: its distance relaxes in ~3e-3 (the frames
    are 5e-3 apart, nearly independent). A fixed step of DT_MACRO is unstable beyond ~1.5 widths
    (Euler's dt k_eff/zeta reaches 2); the adaptive step comes down to ~1e-4 and retries."""
    spec = make_scene([{"kind": "toy_ad_quartic", "k": K_Q, "r0": R0, "cutoff": 1.0}], n=2, kT=KT, noise=True,
                      observers=[{"kind": "trajectory", "every": EVERY}], max_overlap=0.99, chunk=100_000,
                      integrator={"kind": AD, "dt": DT_MACRO, "tolerance": TOL})
    pos = np.array([[R0 / 2, 0.0], [-R0 / 2, 0.0]])
    return Simulation(spec, state=make_snapshot(pos, np.full(2, 1e-8), L=4.0))


def _distances(sim):
    sim.run(steps=50 * EVERY, record=False)
    sim.run(steps=FRAMES * EVERY)
    v = sim.samples["trajectory"].values
    dq = v[:, [0, 2]] - v[:, [1, 3]]  # columns x_0, x_1, y_0, y_1, offset, strain
    dq -= 4.0 * np.round(dq / 4.0)
    return np.hypot(dq[:, 0], dq[:, 1])


def _boltzmann():
    """The radial density r exp(-U(r)/kT) of the relative coordinate (2D), its CDF on a grid."""
    w = (4 * KT / K_Q) ** 0.25
    dens = lambda r: r * np.exp(-K_Q * (r - R0) ** 4 / (4 * KT))  # noqa: E731
    z = integrate.quad(dens, 0.0, R0 + 20 * w, points=[R0])[0]
    grid = np.linspace(R0 - 6 * w, R0 + 6 * w, 4001)
    cdf = integrate.cumulative_trapezoid(dens(grid), grid, initial=0.0) / z
    m2 = integrate.quad(lambda r: (r - R0) ** 2 * dens(r), 0.0, R0 + 20 * w, points=[R0])[0] / z
    return grid, cdf, m2


def _statistics(r):
    grid, cdf, m2 = _boltzmann()
    nb = 40  # bins of equal Boltzmann probability
    edges = np.interp(np.linspace(0, 1, nb + 1)[1:-1], cdf, grid)
    counts = np.bincount(np.searchsorted(edges, r), minlength=nb)
    chi2 = float(((counts - r.size / nb) ** 2 / (r.size / nb)).sum())
    ks = stats.kstest(r, lambda x: np.interp(x, grid, cdf))
    u2 = (r - R0) ** 2
    blocks = u2[: u2.size // 20 * 20].reshape(20, -1).mean(axis=1)
    return chi2, nb - 1, ks, float(u2.mean()) / m2, float(blocks.std(ddof=1) / math.sqrt(20)) / m2


def test_stiff_well_samples_boltzmann_despite_rejections(toy, make_scene, make_snapshot):
    sim = _quartic_pair(make_scene, make_snapshot)
    r = _distances(sim)
    st = sim.integrator_stats
    # the test exercises rejections: about a third of the attempts, and sub-steps far below dt
    assert st["rejected"] > 0.2 * st["accepted"] and 0.5 < st["acceptance_rate"] < 0.8, st
    assert st["min_dt"] < 1e-2 * DT_MACRO < st["mean_dt"] < DT_MACRO, st
    chi2, dof, ks, m2_ratio, m2_se = _statistics(r)
    assert r.size == FRAMES
    assert chi2 < stats.chi2.ppf(0.999, dof), chi2   # measured 37.5 for 39 degrees of freedom
    assert ks.pvalue > 1e-3, ks
    assert abs(m2_ratio - 1.0) < 4 * m2_se and m2_se < 0.02, (m2_ratio, m2_se)


def test_forgetting_the_rejected_noise_would_bias_the_same_run(toy, make_scene, make_snapshot, monkeypatch):
    """The control: a loop that redraws a rejected attempt's noise (its stack emptied on every
    rejection) samples a much narrower distribution (rejections select against the large kicks)."""
    import rheosim.compose.substep_loop as substep_loop

    keep = substep_loop.adaptive_noise

    def redraw(draw_into):
        take, _ = keep(draw_into)
        return take, "\ndepth = 0\n"

    monkeypatch.setattr(substep_loop, "adaptive_noise", redraw)
    sim = _quartic_pair(make_scene, make_snapshot)
    assert "depth = 0" in sim.composition.source
    chi2, dof, ks, m2_ratio, _ = _statistics(_distances(sim))
    assert sim.integrator_stats["rejected"] > 0
    assert m2_ratio < 0.5 and chi2 > 100 * stats.chi2.ppf(0.999, dof) and ks.pvalue < 1e-10, (m2_ratio, chi2)


# --------------------------------------------------------------------------- deterministic error
K_DET, C_DET, GDOT, T_DET, L_DET = 10.0, 40.0, 1.0, 1.0, 10.0
ZETA0 = 3 * math.pi


PAIRS = {"bulk": ([0.3, 0.2], [0.4, 0.5]), "crossing": ([1.0, L_DET / 2 - 0.12], [0.3, 0.4])}


def _spring_run(make_scene, make_snapshot, where, integrator):
    centre, q0 = (np.array(v, float) for v in PAIRS[where])
    pos0 = np.array([centre + q0 / 2, centre - q0 / 2])
    pos0[:, 1] -= L_DET * (pos0[:, 1] >= L_DET / 2)
    spec = make_scene([{"kind": "toy_ad_spring", "k": K_DET, "c": C_DET, "cutoff": 1.5}], n=2, kT=0.0,
                      shear_rate=GDOT, observers=[], integrator=integrator)
    sim = Simulation(spec, state=make_snapshot(pos0, np.full(2, 1e-8), L=L_DET))
    sim.run(steps=round(T_DET / integrator["dt"]))
    return sim


@pytest.mark.parametrize("where", sorted(PAIRS))
def test_deterministic_error_decreases_with_the_tolerance(toy, make_scene, make_snapshot, where, sheared_pair):
    """No noise, shear through the Lees-Edwards boundary, macro step 0.01: the error at T against a
    tight ODE solution falls about tenfold per decade of tolerance (Heun steps sized so that the
    Euler estimate meets it: global error ~ tolerance), with more sub-steps each time."""
    q0 = np.array(PAIRS[where][1], float)
    exact, separation = sheared_pair(K_DET, C_DET, GDOT, ZETA0, T_DET)
    ref = exact(q0)
    errors, subs = [], []
    for tol in (1e-4, 1e-5, 1e-6, 1e-7):
        sim = _spring_run(make_scene, make_snapshot, where, {"kind": AD, "dt": 0.01, "tolerance": tol})
        errors.append(float(np.linalg.norm(separation(sim) - ref)))
        subs.append(sim.integrator_stats["accepted"])
        assert sim.state.strain == pytest.approx(GDOT * sim.integrator_stats["time"], rel=1e-12)
    assert all(a < b for a, b in zip(subs, subs[1:])), subs
    assert all(a > 5 * b for a, b in zip(errors[1:], errors[2:])), errors  # measured ratios 9-10
    assert errors[0] > errors[1] and errors[-1] < 1e-7, errors


def test_a_tolerance_that_never_binds_is_heun_bitwise(toy, make_scene, make_snapshot):
    sim = _spring_run(make_scene, make_snapshot, "crossing", {"kind": AD, "dt": 0.01, "tolerance": 1.0})
    heun = _spring_run(make_scene, make_snapshot, "crossing", {"kind": "heun", "dt": 0.01})
    st = sim.integrator_stats
    assert st["accepted"] == 100 and st["rejected"] == 0 and st["min_dt"] == st["max_dt"] == 0.01
    np.testing.assert_array_equal(sim.positions, heun.positions)
    assert sim.state.offset == heun.state.offset


# --------------------------------------------------------------------------- chunking, shear, schedule
def _dense(make_scene, chunk, noise=True, steps=300, kind=AD, tolerance=1e-3):
    """The dense Brownian scene of the fixed-step tests at dt = zeta/k_n (Euler's limit), so that the
    controller works below dt: rejections, sub-steps, list rebuilds inside macro steps."""
    # the observers of the golden cases (tests/test_golden.py OBS_ALL, sampled at other steps):
    # the Brownian scene then shares the compiled loop of the golden adaptive_le_harm_noise
    spec = make_scene([{"kind": "harmonic", "kn": 1e4}], n=120, phi=0.8, Pe=0.5, noise=noise, steps=steps,
                      observers=[{"kind": "stress", "every": 3}, {"kind": "contacts", "every": 11},
                                 {"kind": "velocity_profile", "every": 5, "bins": 4},
                                 {"kind": "trajectory", "every": 7}], chunk=chunk,
                      integrator={"kind": kind, "dt_fraction": 1.0, "tolerance": tolerance})
    return Simulation(spec)


def _assert_same(a, b):
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.state.strain == b.state.strain and a.state.offset == b.state.offset
    for kind in ("stress", "contacts", "trajectory"):
        np.testing.assert_array_equal(a.samples[kind].values, b.samples[kind].values)
        np.testing.assert_array_equal(a.samples[kind].steps, b.samples[kind].steps)


def test_adaptive_run_is_bitwise_independent_of_chunk_size(make_scene):
    runs = [_dense(make_scene, c).run(steps=300) for c in (1, 7, 1000)]
    st = runs[0].integrator_stats
    assert st["rejected"] > 50 and st["accepted"] > 2 * 300 and runs[0]._nl[2] > 3, st
    for other in runs[1:]:
        _assert_same(runs[0], other)
        assert other.integrator_stats == st
    # neighbour lists that overflow inside macro steps: the chunk returns there and resumes
    tight = _dense(make_scene, 1000)
    resumed = []
    run_chunk = tight.advance_chunk

    def spy(nsteps, record):
        resumed.append(tight.loop_state.inside_step())  # a chunk that starts inside a macro step
        return run_chunk(nsteps, record)

    tight.advance_chunk = spy
    for _ in range(300):
        count = int(tight._start[-1])
        tight._nbr = np.concatenate([tight._nbr[:count], [0]])  # the current list, room for one pair more
        tight.run(steps=1)
    assert tight._nl[2] > runs[0]._nl[2] + 3 and any(resumed)  # overflows, some inside a macro step
    _assert_same(runs[0], tight)


def test_a_plugins_error_estimate_runs_in_the_frameworks_loop(toy, make_scene):
    """The plugin brings only its error estimate: four times Heun-Euler's at twice the tolerance is
    adaptive_heun at the tolerance, bit for bit (the same err^2 / tol^2 in every attempt), with the
    same rejections; at the same tolerance it rejects more. A fragment that sets no e2 is refused."""
    from rheosim.compose import FragmentError

    ref = _dense(make_scene, 1000).run(steps=100)
    scaled = _dense(make_scene, 1000, kind="toy_ad_scaled_heun", tolerance=2e-3)
    assert "e2 = 4.0 * (ex * ex + ey * ey)" in scaled.composition.source
    scaled.run(steps=100)
    _assert_same(ref, scaled)
    assert scaled.integrator_stats == ref.integrator_stats and ref.integrator_stats["rejected"] > 20
    strict = _dense(make_scene, 1000, kind="toy_ad_scaled_heun").run(steps=100)
    assert strict.integrator_stats["rejected"] > ref.integrator_stats["rejected"]
    bad = make_scene([{"kind": "harmonic", "kn": 1e4}], n=20, phi=0.5, noise=True, observers=[],
                     integrator={"kind": "toy_ad_no_error"})
    with pytest.raises(FragmentError, match="must set e2"):
        Simulation(bad)


def test_strain_advances_by_the_accepted_sub_steps_and_samples_sit_on_the_macro_grid(make_scene):
    sim = _dense(make_scene, 1000).run(steps=300)
    st = sim.integrator_stats
    assert st["min_dt"] < 0.5 * st["max_dt"] and st["rejected"] > 0  # variable sub-steps
    gdot, dt, Lx, Ly = sim.gamma_dot, sim.dt, sim.state.Lx, sim.state.Ly
    # strain = gamma_dot * sum of the accepted sub-steps, which fill the 300 macro steps
    assert st["time"] == pytest.approx(300 * dt, rel=1e-12)
    assert sim.state.strain == pytest.approx(gdot * st["time"], rel=1e-12)
    assert st["mean_dt"] == pytest.approx(st["time"] / st["accepted"], rel=1e-12)
    expected_offset = (sim.state.strain * Ly + 0.5 * Lx) % Lx - 0.5 * Lx
    assert sim.state.offset == pytest.approx(expected_offset, abs=1e-9)
    # frames at the starts of macro steps 0, 7, 14, ...: their strain is gamma_dot * step * dt
    frames = sim.samples["trajectory"]
    assert frames.steps.tolist() == list(range(0, 300, 7))
    n = sim.state.n_mobile
    np.testing.assert_allclose(frames.values[:, 2 * n + 1], gdot * dt * frames.steps, rtol=1e-12, atol=1e-15)
    assert sim.samples["stress"].steps.tolist() == list(range(0, 300, 3))


def test_the_carried_state_survives_a_snapshot(make_scene, tmp_path):
    sim = _dense(make_scene, 1000, steps=50).run(steps=50)
    saved = sim.state.integrator
    assert saved["draws"] > 0 and saved["accepted"] == sim.integrator_stats["accepted"]
    sim.save_snapshot(tmp_path / "s.npz")
    loaded = State.load(tmp_path / "s.npz")
    assert loaded.integrator == saved
    again = Simulation(sim.spec, state=loaded)
    assert again.integrator_stats["noise_draws"] == saved["draws"]
    assert again.integrator_stats["next_dt"] == saved["dt_next"]


def test_the_composition_holds_adaptive_code_only_for_the_adaptive_integrator(make_scene):
    fixed = [Simulation(make_scene([{"kind": "harmonic"}], n=50, phi=0.7, noise=True, integrator={"kind": k}))
             for k in ("euler_maruyama", "leimkuhler_matthews", "heun")]
    for sim in fixed:
        src = sim.composition.source
        assert "ad_f" not in src and "st_w" not in src and "dt_macro" not in src
        assert sim.integrator_stats == {} and sim.state.integrator is None
    noisy = _dense(make_scene, 1000)
    cold = _dense(make_scene, 1000, noise=False)
    assert "ad_f" in noisy.composition.source and "kicks0" in noisy.composition.source
    assert "kicks0" not in cold.composition.source and "noise_batch_kernel" not in cold.composition.source
    assert noisy.composition.source.count("forces_fast(") == 3  # definition + two passes per attempt
    # the noise amplitude of the adaptive loop is per unit time (it scales by sqrt(h) itself)
    assert noisy.noise_amp == pytest.approx(math.sqrt(2 * noisy.spec.system.kT / noisy.zeta))


def test_a_step_rejected_at_dt_min_stops_with_the_last_good_state(make_scene, make_snapshot):
    """Two disks overlapping by 1 % under the pure log force (infinite there): every attempt fails."""
    spec = make_scene([{"kind": "entropic_log", "eps_c": 0.1}], n=2, kT=1e-3, shear_rate=1.0, observers=[],
                      integrator={"kind": AD, "dt": 1e-3, "dt_min": 1e-9})
    start = np.array([[0.0, 0.0], [0.99, 0.0]])
    sim = Simulation(spec, state=make_snapshot(start, np.ones(2), L=10.0))
    with pytest.raises(SimulationError, match=r"rejected at its smallest size integrator\.dt_min = 1e-09") as err:
        sim.run(steps=5)
    assert re.search(r"lower integrator\.dt_min or raise the tolerance", str(err.value))
    np.testing.assert_array_equal(err.value.state.positions, start)
    assert err.value.state.step == 0 and sim.integrator_stats["rejected"] == 0  # restored with the state


# --------------------------------------------------------------------------- time-averaged samples
def test_stress_sample_is_the_time_average_over_the_macro_step(make_scene, make_snapshot):
    """Two free disks pushed open by the pure kT/h force: h(t)^2 = h0^2 + 4 kT t / zeta exactly,
    and over a macro step [t0, t1] the stress averages to
    (1/(A dt)) int kT (1 + h)/h dt = zeta [(h1 - h0) + (h1^2 - h0^2)/2] / (2 A dt)
    (dt = zeta h dh / (2 kT)). The sample at the macro step's start alone, kT (1 + h0)/(h0 A),
    is 1.6 times that here: the force kT/h falls as the gap opens during the macro step."""
    kT, h0, dt, L = 1e-3, 1e-3, 0.01, 10.0
    spec = make_scene([{"kind": "entropic_log", "eps_c": 0.1}], n=2, kT=kT, steps=5,
                      integrator={"kind": AD, "dt": dt, "tolerance": 1e-8})
    state = make_snapshot([[-0.5 - h0 / 2, 0.0], [0.5 + h0 / 2, 0.0]], [1.0, 1.0], L=L)
    sim = Simulation(spec, state=state).run(steps=5)
    zeta, area = sim.zeta, L * L
    t = dt * np.arange(6)
    h = np.sqrt(h0 ** 2 + 4 * kT * t / zeta)
    exact = zeta * ((h[1:] - h[:-1]) + 0.5 * (h[1:] ** 2 - h[:-1] ** 2)) / (2 * area * dt)
    s_xx = sim.samples["stress"].values[:, 0]  # columns S_xx, S_xy, S_yy
    np.testing.assert_allclose(s_xx, exact, rtol=2e-3)
    snapshot0 = kT * (1 + h0) / (h0 * area)
    assert snapshot0 > 1.5 * exact[0]
    assert sim.integrator_stats["accepted"] > 50  # many sub-steps per macro step
