"""Stability suite (issue 4): stiff and extreme scenes either run correctly or stop clearly.

Each case of ``rheosim.validation.cases()`` is one parametrized test. It asserts the expected
outcome: ``stable-and-correct`` (agrees with a dt/4 reference within 3 paired standard errors,
the error of the difference of the two runs, which share their start, and resolves a 5 %
difference; or agrees with a deterministic/exact reference to a stated tolerance) or
``clear-stop`` (SpecError
before anything runs, or SimulationError with a good last state, the message naming the cause
and a remedy). ``silent-wrong`` and ``unclear-stop`` always fail. A statistical short form that
runs without a stop but cannot resolve a 5 % difference is ``stable-unresolved``: it passes as a
stability check only (the run neither stops nor is shown wrong) and says so in its record. Cases where the framework is
known to fall short today are marked xfail with the reason (see docs/stability.md); they turn
into XPASS once the framework is fixed, and the marker should then go.

Long forms are marked ``slow`` and run only with RHEOSIM_FULL=1.
"""
from __future__ import annotations

import os

import pytest

from rheosim.validation import (STABLE, STOP, UNRESOLVED, cases, compressed_state, dense_stability_limit,
                               harmonic_hessian_lmax, pair_overshoot_limit)

FULL = os.environ.get("RHEOSIM_FULL") == "1"
SLOW = [pytest.mark.slow, pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1")]


def _param(case):
    marks = list(SLOW) if case.slow else []
    if case.known_gap:
        marks.append(pytest.mark.xfail(reason=case.known_gap, strict=False))
    return pytest.param(case, id=case.name, marks=marks)


@pytest.mark.parametrize("case", [_param(c) for c in cases(quick=False)])
def test_case(case, record_property):
    res = case()
    for key in ("outcome", "message", "wall_s", "steps", "ns_per_particle_step"):
        record_property(key, getattr(res, key))
    detail = f"{res.outcome}: {res.message!r} {res.checks}"
    record_property("resolves", res.checks.get("resolves", True))
    assert res.outcome in (STABLE, STOP, UNRESOLVED), detail
    expected = (STABLE, UNRESOLVED) if case.expected == STABLE and res.outcome == UNRESOLVED else (case.expected,)
    assert res.outcome in expected, detail
    if res.outcome == STOP:
        assert res.checks["cause_named"], f"cause /{case.cause}/ not named: {res.message!r}"
        assert res.checks["remedy_named"], f"remedy /{case.remedy}/ not named: {res.message!r}"
        assert res.checks["good_state"], detail
    else:
        assert res.steps > 0 and res.ns_per_particle_step > 0


def test_a_pair_of_mobile_disks_overshoots_above_half_zeta_over_k():
    """One Euler step multiplies the overlap of two mobile disks by 1 - 2 dt k/zeta: it opens
    the contact in one step above dt k/zeta = 1/2 (1 against a fixed disk)."""
    mobile, theory = pair_overshoot_limit(fixed_partner=False)
    assert theory == 0.5 and abs(mobile - theory) < 0.005
    fixed, theory_fixed = pair_overshoot_limit(fixed_partner=True)
    assert theory_fixed == 1.0 and fixed > 0.99


def test_dense_packing_goes_unstable_where_the_hessian_says():
    """A compressed packing (all disks caged): a tiny perturbation grows above
    dt k/zeta = 2 k/lambda_max, well below the framework's refusal threshold of 1."""
    measured, theory = dense_stability_limit()
    assert abs(measured - theory) < 0.02 * theory, (measured, theory)
    assert theory < 0.5
    # the Hessian of a single pair with a mobile partner: lambda_max = 2 k_n, limit 1
    from rheosim.validation import two_disks

    assert abs(harmonic_hessian_lmax(two_disks(-0.01), 1e4) - 2e4) < 1e-6 * 2e4
    assert compressed_state().phi > 0.86


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1")
@pytest.mark.parametrize("n", [100, 200])
def test_dense_limit_is_below_one_half_at_larger_n(n):
    measured, theory = dense_stability_limit(n=n)
    assert abs(measured - theory) < 0.02 * theory and theory < 0.5
