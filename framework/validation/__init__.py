"""Validation suites, apart from the runtime: the stability suite (stiff and extreme scenes,
each either stable and correct or a clear stop: :mod:`.cases`, judged by :mod:`.judging`, built
from :mod:`.fixtures`, with the measured limits of :mod:`.limits`) and the error-against-run-time
study of ``rheosim converge`` (:mod:`.convergence`).


``stable-and-correct``
    the run finished and agrees with a reference: the same scene at a quarter of the time step,
    or Euler-Maruyama at a small dt (the mean P, tau and, for harmonic contacts, z agree within
    three combined standard errors; for deterministic cases the trajectory agrees to a stated
    tolerance), or an exact solution;
``clear-stop``
    a SpecError before anything ran, or a SimulationError whose state is a good one, with a
    message naming the cause and a remedy (each case states the words it looks for);
``silent-wrong``
    the run finished but disagrees with the reference: the worst outcome;
``unclear-stop``
    it stopped, but the message misses the cause or the remedy (or the state kept is bad).

    from rheosim.validation import run_stability_suite
    results = run_stability_suite(quick=True)     # the short form, under a minute here
    for r in results:
        print(r.name, r.outcome, r.message, r.wall_s, r.steps, r.ns_per_particle_step)
"""
from rheosim.validation.cases import cases, run_stability_suite
from rheosim.validation.fixtures import (compressed_state, harmonic_hessian_lmax, max_relative_overlap, packing_state, pair_gaps,
                       relaxed_entropic_state, scene, squeezed_state, two_disks)
from rheosim.validation.judging import OUTCOMES, STABLE, STOP, UNCLEAR, UNRESOLVED, WRONG, Case, Result
from rheosim.validation.limits import bisect, dense_stability_limit, pair_overshoot_limit

__all__ = ["OUTCOMES", "STABLE", "STOP", "UNCLEAR", "UNRESOLVED", "WRONG", "Case", "Result", "bisect", "cases",
           "compressed_state", "dense_stability_limit", "harmonic_hessian_lmax", "max_relative_overlap",
           "packing_state", "pair_gaps", "pair_overshoot_limit", "relaxed_entropic_state", "run_stability_suite",
           "scene", "squeezed_state", "two_disks"]
