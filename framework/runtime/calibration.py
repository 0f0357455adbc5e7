"""The stiffness rule: k_n = (k_n/P) * P, with the pressure P measured at the scene's state point.

The rigid limit needs contacts about 10^4 times stiffer than the pressure, but P is an output
at fixed phi. :func:`calibrated_scene` iterates k_{m+1} = r P(k_m) with short runs until the
relative change is below the tolerance. Below jamming P hardly depends on k_n once k_n >> P,
so the iteration contracts quickly; when it does not converge the result says so. Under an
imposed pressure (boundary pressure_walls) P is known, and k_n = (k_n/P) P is set without a run.
"""
from __future__ import annotations

import json
import math

from rheosim.core.registry import STRESS_OBSERVER
from rheosim.runtime.simulation import Simulation
from rheosim.scene.specs import parse_scene


def with_kn(spec, kn: float):
    """The scene with every potential's contact stiffness (``Potential.stiffness_field``) set to
    ``kn`` (and no stiffness rule)."""
    pots = [p.with_contact_stiffness(kn) for p in spec.potentials]
    return parse_scene({**spec.model_dump(), "potentials": [p.model_dump() for p in pots], "stiffness": None})


def measure_pressure(spec, kn: float, state=None) -> tuple[float, float]:
    """Mean P [E/d^2] (and its standard error) of a short run at stiffness ``kn``."""
    from rheosim.core.statistics import mean_with_error

    rule = spec.stiffness
    stress = [o for o in spec.observers if o.kind == STRESS_OBSERVER]
    every = stress[0].every if stress else 20
    probe = with_kn(spec, kn)
    probe = parse_scene({**probe.model_dump(), "observers": [{"kind": STRESS_OBSERVER, "every": every}],
                         "run": {**probe.run.model_dump(), "progress": False}})
    sim = Simulation(probe, state=state)
    if rule.equilibration_strain:
        sim.run(strain=rule.equilibration_strain, record=False)
    sim.run(strain=rule.strain)
    p_series = sim.samples[STRESS_OBSERVER].values[:, 2]
    est = mean_with_error(p_series)
    return float(est.mean), float(est.stderr)


def calibrated_scene(spec, state=None):
    """(scene with k_n set by the rule, record dict); the scene unchanged and {} without a rule.

    ``state``: the start of the calibration runs (default: the scene's own packing). The record's
    ``calibration_history`` (JSON) lists each run's k_n, P and its error; ``kn_calibrated`` the result."""
    rule = spec.stiffness
    if rule is None:
        return spec, {}
    imposed = getattr(spec.boundary, "pressure", None)
    if imposed is not None:  # walls under an imposed stress: P is known before the run (SPEC 1)
        kn = rule.kn_over_P * float(imposed)
        return with_kn(spec, kn), {"kn_calibrated": kn, "calibration_P": float(imposed),
                                   "calibration_iterations": 0, "calibration_converged": 1,
                                   "calibration_history": "[]"}
    kn = max(p.contact_stiffness for p in spec.potentials if p.contact_stiffness is not None)
    history = []
    converged = False
    for _ in range(rule.max_iterations):
        p, p_err = measure_pressure(spec, kn, state)
        if not (p > 0 and math.isfinite(p)):
            raise ValueError(f"stiffness: the calibration run at k_n = {kn:.4g} measured P = {p:.3g}; "
                             "a pressure rule needs P > 0 (a jammed or sheared state)")
        new = rule.kn_over_P * p
        history.append({"kn": kn, "P": p, "P_err": p_err, "kn_next": new})
        change = abs(new - kn) / kn
        kn = new
        if change < rule.tolerance:
            converged = True
            break
    record = {
        "kn_calibrated": kn,
        "calibration_P": history[-1]["P"],
        "calibration_iterations": len(history),
        "calibration_converged": int(converged),
        "calibration_history": json.dumps(history),
    }
    if not converged:
        record["calibration_warning"] = (
            f"stiffness: k_n did not settle within {rule.tolerance:.0%} in {rule.max_iterations} runs "
            f"(last change {abs(history[-1]['kn_next'] - history[-1]['kn']) / history[-1]['kn']:.1%}); "
            "raise stiffness.max_iterations or stiffness.strain")
    return with_kn(spec, kn), record


def calibrated_simulation(spec, state=None) -> Simulation:
    """The Simulation of a scene, its [stiffness] rule applied first: the calibration runs (from
    ``state``, default the scene's own packing) set k_n, and the Simulation is built at that k_n with
    the record (``sim.calibration``) and the scene as given (``sim.scene_json``, a resume matches it).
    Without a rule, ``Simulation(spec, state)``."""
    given = parse_scene(spec)
    if given.stiffness is None:
        return Simulation(given, state=state)
    calibrated, record = calibrated_scene(given, state=state)
    return Simulation(calibrated, state=state, calibration=record, given=given)


__all__ = ["calibrated_scene", "calibrated_simulation", "measure_pressure", "with_kn"]
