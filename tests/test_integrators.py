"""Integrators: Euler-Maruyama, Leimkuhler-Matthews and stochastic Heun against exact results.

* Weak order on an Ornstein-Uhlenbeck process (the stationary variance of a harmonic pair,
  against each scheme's exact discrete value).
* Deterministic order of the trajectory error (a nonlinear spring under shear, also across
  the Lees-Edwards boundary).
* Bitwise independence of the chunk size, the neighbour list serving both force passes of
  Heun, and a composition that contains only the force passes the integrator needs.

The toy potential of these tests, a zero-rest-length spring, is written to a temporary
module and registered like a third-party plugin (the generated loop imports its kernel by
module and name).
"""
from __future__ import annotations

import importlib
import math
import sys

import numpy as np
import pytest

from rheosim.core import registry
from rheosim.runtime.simulation import Simulation, SimulationError
from rheosim.scene.specs import scene_model

TOY_NOISE = '''
from typing import Callable, ClassVar, Literal

from rheosim.plugins.noise.brownian import Brownian
from rheosim.core.registry import register


@register
class ToyScalarBrownian(Brownian):
    """The built-in Brownian noise without its batch kernel: drawn disk by disk."""

    kind: Literal["toy_scalar_brownian"] = "toy_scalar_brownian"
    batch_kernel: ClassVar[Callable | None] = None
'''

EM, LM, HEUN = "euler_maruyama", "leimkuhler_matthews", "heun"
ZETA0 = 3 * math.pi  # drag of the tiny disks used here (phi ~ 0)


@pytest.fixture(scope="module")
def toy(tmp_path_factory, spring_plugin):
    path = tmp_path_factory.mktemp("toy_integrators")
    (path / "toy_rheosim_spring.py").write_text(
        '"""Zero-rest-length spring and a per-disk Brownian noise (test plugins)."""\n'
        + spring_plugin("toy_spring", "ToySpring") + TOY_NOISE)
    sys.path.insert(0, str(path))
    module = importlib.import_module("toy_rheosim_spring")
    yield module
    sys.path.remove(str(path))
    for kind, name in (("potential", "toy_spring"), ("noise", "toy_scalar_brownian")):
        registry._registry[kind].pop(name, None)
        registry._origin.pop((kind, name), None)
    sys.modules.pop("toy_rheosim_spring", None)
    scene_model.cache_clear()


# --------------------------------------------------------------------------- weak order (OU)
K_OU, KT_OU = 1.0e4, 1.0      # kT/k = 1e-4: the pair's extent sigma = 0.01 d, far below the cut-off
SPACING, M = 3.0, 45          # 45 x 45 pairs on a grid, 3 d apart (cut-off 0.2 d + skin 0.3 d)


def _ou_exact(integrator: str, a: float) -> float:
    """Stationary <q_x^2> / (kT/k) of the discrete scheme for the relative coordinate q.

    Each disk feels -k q (q = r_i - r_j for disk i), so q follows dq = -theta q dt + dW with
    theta = 2k/zeta and per-step noise variance s^2 = 2 (2 kT dt/zeta) = 2 a kT/k, a = theta dt.
    * EM:   q' = (1-a) q + e:  V = (1-a)^2 V + s^2                  ->  V = (kT/k) / (1 - a/2).
    * LM:   q' = (1-a) q + (e + e')/2. With p = q - e/2 (independent of e),
            p' = (1-a) p + (1 - a/2) e, so Var p = (1-a/2)^2 s^2 / (1-(1-a)^2) = (1 - a/2) kT/k
            and V = Var p + s^2/4 = kT/k exactly, for every stable a (0 < a < 2).
    * Heun: q* = (1-a) q + e, q' = q - (a/2)(q + q*) + e = A q + B e with A = 1 - a + a^2/2,
            B = 1 - a/2: V = B^2 s^2/(1 - A^2) = (kT/k) / (1 + a^2/(2 (2-a))). Its stress sample is
            that of the force the step applies, the average of the two stages (Observer.time_average),
            so it measures (<q^2> + <q*^2>)/2 = (V (1 + (1-a)^2) + s^2)/2: bias +a^2/4 + O(a^3).
    """
    if integrator == EM:
        return 1.0 / (1.0 - 0.5 * a)
    if integrator == LM:
        return 1.0
    v = 1.0 / (1.0 + a * a / (2.0 * (2.0 - a)))
    return 0.5 * (v * (1.0 + (1.0 - a) ** 2) + 2.0 * a)


def _ou_coefficient(integrator: str, a: float) -> float:
    """The recursion's coefficient A (q' = A q + noise): sets the correlation time."""
    return 1.0 - a + 0.5 * a * a if integrator == HEUN else 1.0 - a


def _ou_run(make_scene, make_snapshot, integrator: str, a: float):
    """Measured <q_x^2>/(kT/k) and its standard error, from the stress observer.

    Many independent pairs in one big unsheared box; S_xx + S_yy = -(k/A) sum_pairs |q|^2, so
    every sample is the average over 2025 pairs x 2 components. Safety checks of the
    Simulation that must not trip: the overlap check (r/d_ij > 1 - max_overlap for the pairs
    in range: tiny disks, d = 1e-8, with max_overlap 0.99), max_step (one step moves a disk by
    ~ sqrt(a) 0.01 d << 0.5 d), the stiffness bound dt k/zeta = a/2 < 1 (raised from its default 0.3: an isolated spring is
    stable up to 1), and pairs that stay
    far apart (their centres diffuse ~0.3 d during a run; 2.6 d of clearance).
    """
    rng = np.random.default_rng(11)
    L = SPACING * M
    g = (np.arange(M) + 0.5) * SPACING - L / 2
    centres = np.column_stack([c.ravel() for c in np.meshgrid(g, g)])
    npair = centres.shape[0]
    q = rng.normal(0.0, math.sqrt(KT_OU / K_OU), (npair, 2))  # close to stationary already
    pos = np.empty((2 * npair, 2))
    pos[0::2] = centres + q / 2
    pos[1::2] = centres - q / 2
    dt = a * ZETA0 / (2 * K_OU)
    spec = make_scene([{"kind": "toy_spring", "k": K_OU, "cutoff": 0.2}], n=2 * npair, kT=KT_OU, noise=True,
                      observers=[{"kind": "stress", "every": 1}], integrator={"kind": integrator, "dt": dt},
                      max_overlap=0.99, max_dt_stiffness=1.0)  # isolated springs: stable up to a = 2
    sim = Simulation(spec, state=make_snapshot(pos, np.full(2 * npair, 1e-8), L=L))
    assert abs(sim.zeta - ZETA0) < 1e-9 * ZETA0
    A = _ou_coefficient(integrator, a)
    tau = (1 + A * A) / (1 - A * A)  # integrated autocorrelation time of q^2, in steps
    nsamp = int(600 * tau)
    sim.run(steps=int(12 / a), record=False)  # relax the O(a) mismatch of the start
    sim.run(steps=nsamp)
    S = sim.samples["stress"].values
    assert S.shape[0] == nsamp
    v = -(S[:, 0] + S[:, 2]) * L * L / (2 * K_OU * npair) / (KT_OU / K_OU)
    blocks = v[: nsamp // 20 * 20].reshape(20, -1).mean(axis=1)  # 20 blocks of >= 30 tau
    return float(v.mean()), float(blocks.std(ddof=1) / math.sqrt(20))


def test_ou_stationary_variance_gives_each_schemes_weak_order(toy, make_scene, make_snapshot):
    """EM: bias (kT/k)(a/2)/(1-a/2), order 1; Heun: +(kT/k) a^2/4 + ..., order 2; LM: exact."""
    avals = (0.1, 0.2, 0.4, 0.8, 1.2)
    bias = {}
    for integ in (EM, LM, HEUN):
        b = []
        for a in avals:
            v, se = _ou_run(make_scene, make_snapshot, integ, a)
            exact = _ou_exact(integ, a)
            assert se < 1.5e-3 * exact, (integ, a, se)  # precise enough to tell the schemes apart
            assert abs(v - exact) < 4.5 * se, (integ, a, v, exact, se)
            b.append((v - 1.0, se))
        bias[integ] = b
    # LM: no bias at any stable step, where EM's reaches +150 % and Heun's +47 %
    for b_lm, se_lm in bias[LM]:
        assert abs(b_lm) < 4.5 * se_lm
    assert bias[EM][-1][0] > 1.0 and bias[HEUN][-1][0] > 0.4
    # orders: local slopes d ln|bias| / d ln a (exact values: EM 1.08, 1.17; Heun 2.12, 2.14)
    def slope(integ, i):
        return math.log(abs(bias[integ][i + 1][0]) / abs(bias[integ][i][0])) / math.log(avals[i + 1] / avals[i])
    for i in (0, 1):  # a = 0.1 -> 0.2 -> 0.4
        assert 0.9 < slope(EM, i) < 1.3, (i, slope(EM, i))
    for i in (1, 2):  # a = 0.2 -> 0.4 -> 0.8 (at a = 0.1 Heun's bias, 0.26 %, is near the noise)
        assert 1.7 < slope(HEUN, i) < 2.6, (i, slope(HEUN, i))


# --------------------------------------------------------------------------- deterministic order
K_DET, C_DET, GDOT, T_DET, L_DET = 10.0, 40.0, 1.0, 1.0, 10.0


PAIRS = {  # centre, initial q = r_0 - r_1
    "bulk": ([0.3, 0.2], [0.4, 0.5]),
    "straddling": ([1.0, L_DET / 2], [0.3, 0.4]),           # symmetric about the boundary: nobody crosses
    "crossing": ([1.0, L_DET / 2 - 0.12], [0.3, 0.4]),      # the upper disk crosses y = Ly/2 on the way
}


@pytest.mark.parametrize("where", sorted(PAIRS))
def test_deterministic_trajectory_error_converges_at_each_schemes_order(toy, make_scene, make_snapshot, where,
                                                                       sheared_pair):
    """No noise, a nonlinear spring, shear gamma_dot = 1 through Lees-Edwards boundaries: the error
    of q(T) against a tight ODE solution falls as dt^2 for Heun and as dt for EM and LM (which
    without noise is EM, bitwise)."""
    centre, q0 = (np.array(v, float) for v in PAIRS[where])
    exact, separation = sheared_pair(K_DET, C_DET, GDOT, ZETA0, T_DET)
    ref = exact(q0)
    pos0 = np.array([centre + q0 / 2, centre - q0 / 2])
    pos0[:, 1] -= L_DET * (pos0[:, 1] >= L_DET / 2)  # into the cell (strain 0: no x shift)
    errors = {}
    finals = {}
    for integ in (EM, LM, HEUN):
        err = []
        for nsteps in (100, 200, 400, 800):
            spec = make_scene([{"kind": "toy_spring", "k": K_DET, "c": C_DET, "cutoff": 1.5}], n=2, kT=0.0,
                              shear_rate=GDOT, observers=[], integrator={"kind": integ, "dt": T_DET / nsteps})
            sim = Simulation(spec, state=make_snapshot(pos0, np.full(2, 1e-8), L=L_DET))
            sim.run(steps=nsteps)
            q = separation(sim)
            err.append(float(np.linalg.norm(q - ref)))
            finals[integ, nsteps] = sim.positions
        errors[integ] = np.array(err)
    orders = {k: np.log2(e[:-1] / e[1:]) for k, e in errors.items()}
    assert np.all((orders[HEUN] > 1.9) & (orders[HEUN] < 2.1)), (orders, errors)
    assert errors[HEUN][-1] < 1e-6
    for integ in (EM, LM):
        assert np.all((orders[integ] > 0.9) & (orders[integ] < 1.15)), (integ, orders, errors)
    for nsteps in (100, 800):
        np.testing.assert_array_equal(finals[LM, nsteps], finals[EM, nsteps])


# --------------------------------------------------------------------------- chunking and composition
# the golden cases' observers (tests/test_golden.py OBS_ALL): these runs then share the golden
# cases' compiled loops (lm_le_harm_noise, heun_le_harm_noise, em_le_harm_noise_all) instead of
# compiling three of their own; the chunking checks read stress and contacts
DENSE_OBSERVERS = [{"kind": "stress", "every": 3}, {"kind": "contacts", "every": 7},
                   {"kind": "velocity_profile", "every": 5, "bins": 4}, {"kind": "trajectory", "every": 50}]


def _dense(make_scene, integrator, chunk, noise=True, seed=7, steps=700):
    spec = make_scene([{"kind": "harmonic", "kn": 1e4}], n=120, phi=0.8, Pe=0.5, noise=noise,
                      observers=DENSE_OBSERVERS, steps=steps, chunk=chunk, integrator={"kind": integrator})
    spec["system"]["seed"] = seed
    return Simulation(spec)


@pytest.mark.parametrize("integrator", [LM, HEUN])
def test_brownian_run_is_bitwise_independent_of_chunk_size(make_scene, integrator):
    runs = [_dense(make_scene, integrator, c).run(steps=700) for c in (1, 7, 1000)]
    assert runs[0].steps_run == 700 and runs[0]._nl[2] > 1  # the neighbour list was rebuilt on the way
    for other in runs[1:]:
        np.testing.assert_array_equal(runs[0].positions, other.positions)
        for kind in ("stress", "contacts"):
            np.testing.assert_array_equal(runs[0].samples[kind].values, other.samples[kind].values)
            np.testing.assert_array_equal(runs[0].samples[kind].steps, other.samples[kind].steps)
    em = _dense(make_scene, EM, 1000).run(steps=700)
    assert not np.array_equal(em.positions, runs[0].positions)
    assert not np.array_equal(_dense(make_scene, integrator, 1000, seed=8).run(steps=700).positions,
                              runs[0].positions)


def test_leimkuhler_matthews_noise_of_the_next_step_per_disk_equals_batch(toy, make_scene):
    """A noise without a batch kernel is drawn disk by disk at (step, i) and (step + 1, i): the same
    numbers as the rotated batches, so the same trajectory, bitwise."""
    batch = _dense(make_scene, LM, 50, steps=200)
    spec = batch.spec.model_copy(update={"noise": registry.components("noise")["toy_scalar_brownian"]()})
    scalar = Simulation(spec)
    assert "noise_batch_kernel" not in scalar.composition.source
    assert "noise_kernel(noise_key, step + 1, i" in scalar.composition.source
    batch.run(steps=200)
    scalar.run(steps=200)
    np.testing.assert_array_equal(batch.positions, scalar.positions)


def test_heun_stress_samples_the_force_the_step_applies(make_scene, make_snapshot):
    """Two overlapping disks, athermal and unsheared: a Heun step moves the pair by the average of
    the forces at r and at the predictor r* = r + 2 dt k (d - r)/zeta, and the stress sample is
    that average, (sigma(r) + sigma(r*))/2 with sigma_xx = k (d - r) r / A (Observer.time_average);
    the contacts observer (not time-averaged) samples the start of the step."""
    k, r0, L, dt = 1e3, 0.99, 10.0, 2e-3
    spec = make_scene([{"kind": "harmonic", "kn": k}], n=2, kT=0.0, shear_rate=0.0, steps=1,
                      observers=[{"kind": "stress", "every": 1}, {"kind": "contacts", "every": 1}],
                      integrator={"kind": HEUN, "dt": dt})
    sim = Simulation(spec, state=make_snapshot([[-r0 / 2, 0.0], [r0 / 2, 0.0]], [1.0, 1.0], L=L)).run(steps=1)
    zeta, area = sim.zeta, L * L
    r_star = r0 + 2 * dt * k * (1 - r0) / zeta

    def sigma_xx(r):
        return k * (1 - r) * r / area

    got = sim.samples["stress"].values[0]
    assert got[0] == pytest.approx(0.5 * (sigma_xx(r0) + sigma_xx(r_star)), rel=1e-12)
    assert abs(got[1]) < 1e-15 and abs(got[2]) < 1e-15  # the pair lies along x
    assert got[0] < sigma_xx(r0) * (1 - 1e-3)  # not the start-of-step value
    r1 = r0 + dt * k * ((1 - r0) + (1 - r_star)) / zeta  # the Heun step itself
    gap = sim.positions[1, 0] - sim.positions[0, 0]
    assert gap == pytest.approx(r1, rel=1e-13)
    assert sim.samples["contacts"].values[0, 1] == pytest.approx(1 - r0, rel=1e-12)


def _source_of_run_chunk(sim):
    src = sim.composition.source
    return src[src.index("def run_chunk"):]


def test_composition_has_a_second_force_pass_only_for_two_stage_integrators(make_scene):
    em = _dense(make_scene, EM, 1000)
    heun = _dense(make_scene, HEUN, 1000)
    lm = _dense(make_scene, LM, 1000)
    for sim, passes in ((em, 1), (lm, 1), (heun, 2)):
        loop = _source_of_run_chunk(sim)
        # a pair-force pass is a call of the fast pass (the observer pass only replaces the first)
        assert loop.count("forces_fast(") == passes, sim.spec.integrator.kind
        assert ("pos2" in loop) == (passes == 2) and ("force2" in loop) == (passes == 2)
        assert type(sim.spec.integrator).force_evaluations == passes
        assert sim.composition.components["integrator"] == [sim.spec.integrator.kind]
    assert "forces_fast(pos2, diam, start, nbr, sel, scratch, force2, Lx, Ly, off_next" in \
        _source_of_run_chunk(heun)
    # noise: one batch per step for every scheme (LM reuses its next-step batch); none if athermal
    for sim in (em, heun, lm):
        assert _source_of_run_chunk(sim).count("noise_batch_kernel(") == (2 if sim is lm else 1)
    assert "kicks1" in _source_of_run_chunk(lm) and "kicks1" not in _source_of_run_chunk(heun)
    cold = _dense(make_scene, LM, 1000, noise=False)
    assert "kicks" not in cold.composition.source and "nx0" not in cold.composition.source
    assert len({em.composition.key, heun.composition.key, lm.composition.key, cold.composition.key}) == 4


# --------------------------------------------------------------------------- one list, two passes
def _shooters(make_scene, make_snapshot, gap, skin):
    """Two overlapping pairs that fire a disk each, head-on, at each other across a gap just
    over the skin: a pair that the list built at step 0 lacks comes into contact at Heun's
    predicted positions of step 1 unless the rebuild criterion accounts for the predictor."""
    x = np.array([-1.7, -1.0, gap, gap + 0.7])
    # the observer kinds of the Heun stress test (one compiled loop for both), never sampled in these
    # 20 steps, so that the steps run the observer-free force pass
    quiet = [{"kind": "stress", "every": 10_000}, {"kind": "contacts", "every": 10_000}]
    spec = make_scene([{"kind": "harmonic", "kn": 1e3}], n=4, kT=0.0, shear_rate=0.0, observers=quiet, skin=skin,
                      integrator={"kind": HEUN}, max_overlap=0.5)
    return Simulation(spec, state=make_snapshot(np.column_stack([x, np.zeros(4)]), np.ones(4), L=10.0))


@pytest.mark.parametrize("gap", [0.052, 0.055])
def test_heun_neighbour_list_covers_the_predicted_positions(make_scene, make_snapshot, gap):
    tight = _shooters(make_scene, make_snapshot, gap, 0.05).run(steps=20)
    loose = _shooters(make_scene, make_snapshot, gap, 1.0).run(steps=20)  # one list, never rebuilt
    assert loose._nl[2] == 1 and tight._nl[2] > 1
    # without the predictor in the criterion these differ by 3e-6 .. 2e-5
    np.testing.assert_allclose(tight.positions, loose.positions, rtol=0, atol=1e-13)


def test_heun_refuses_a_skin_too_thin_for_one_step(make_scene):
    sim = _dense(make_scene, HEUN, 1000)
    spec = sim.spec.model_copy(update={"run": sim.spec.run.model_copy(update={"skin": 0.002})})
    with pytest.raises(SimulationError, match=r"raise run.skin \(now 0.002\)"):
        Simulation(spec).run(steps=5)


def test_integrator_contract_is_checked_when_composed():
    from typing import Literal

    from rheosim.compose import compose
    from rheosim.core.components import Integrator
    from rheosim.plugins.boundaries.lees_edwards import LeesEdwards
    from rheosim.plugins.potentials.harmonic import Harmonic

    class NoCorrector(Integrator):
        kind: Literal["no_corrector"] = "no_corrector"
        force_evaluations = 2
        displacement = "ddx = dt * fx * iz\nddy = dt * fy * iz\n{noise}"

    class NoNoise(Integrator):
        kind: Literal["no_noise"] = "no_noise"
        displacement = "ddx = dt * fx * iz\nddy = dt * fy * iz"

    with pytest.raises(ValueError, match="'no_corrector': a corrector fragment is needed"):
        compose([Harmonic()], None, LeesEdwards(), NoCorrector(), [])
    with pytest.raises(ValueError, match=r"'no_noise': displacement has no \{noise\} field"):
        compose([Harmonic()], None, LeesEdwards(), NoNoise(), [])
