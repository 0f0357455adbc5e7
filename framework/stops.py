"""Why a run stopped: the messages of the loop's stop codes (each naming the cause and what to
change), and the numbers that fill them."""
from __future__ import annotations

import math

STATUS_MESSAGES = {
    2: "a step moved a disk by more than run.max_step = {max_step} d relative to the flow (or produced NaN): the time "
       "step is too large for the forces; {lower_dt}{or_kn}",
    3: "an overlap (d_ij - r)/d_ij exceeded run.max_overlap = {max_overlap}: the contacts are too soft "
       "for this pressure (raise k_n) or the time step too large ({lower_dt})",
    4: "a mobile disk escaped through a wall: raise boundaries.walls.wall_layer or lower the time step",
    5: "a predictor step moved a disk by about half the Verlet skin or more (or produced NaN), so one neighbour "
       "list cannot serve both force evaluations of the step: raise run.skin (now {skin}) or {lower_dt}",
    6: "a step {change} of the pair ({i}, {j}) from {g:.3g} d to {g2:.3g} d, by {c:.0%} of {which}: more than "
       "run.max_gap_closure = {f}; the largest dt that keeps the change under that fraction is about "
       "{dt_ok:.3g} (now dt = {dt:.3g}; {scaling}): lower integrator.dt (or dt_fraction), or use the "
       "adaptive_heun integrator, which retries such a step smaller",
    7: "an adaptive step was rejected at its smallest size integrator.dt_min = {dt_min:.3g} (error estimate "
       "{err:.3g} d against integrator.tolerance = {tol:.3g} d): the forces are too stiff or singular there "
       "(an overlap under a potential unbounded at contact?); lower integrator.dt_min or raise the tolerance",
}
# prefixed to messages 2 and 7 when the state kept (where the chunk started) already has an infinite force
START_OVERLAP = ("the state at step {step} already has a pair at or inside contact under a potential unbounded "
                 "there (an infinite force): start from a state without overlaps (the random packing leaves "
                 "overlaps below 1 %: relax it under generalized_entropic first)")


def status_details(sim, status: int) -> dict:
    """Fields of the status messages: the dt remedy, and those of the status-6 and status-7 messages."""
    explicit = sim.spec.integrator.dt is not None
    out = {"lower_dt": f"lower integrator.{'dt' if explicit else 'dt_fraction'} (now dt = {sim.dt:.3g})",
           "or_kn": " or raise k_n consistently" if any(p.stiffness_field for p in sim.spec.potentials) else ""}
    if status == 6:
        c, g, g2, i, j = (float(v) for v in sim._gap_diag)
        f = sim.max_gap_closure
        noisy = sim.spec.noise is not None
        # the change |g2 - g|/g grows ~ dt under a drift, ~ sqrt(dt) under the noise (then the
        # smaller estimate); it may reach f closing, f/(1 - f) opening (g2 = g/(1 - f))
        opened = g2 > g
        x_ok = (f / (1.0 - f) if f < 1.0 else math.inf) if opened else f
        x = abs(g2 - g) / g
        dt_ok = sim.dt * min(1.0, x_ok / x) ** (2 if noisy else 1)
        scaling = ("the noise dominates a change at small dt, change ~ sqrt(dt)" if noisy
                   else "change ~ dt for a drift")
        # the fraction is of the smaller gap: (g - g2)/g closing, (g2 - g)/g2 opening
        out.update(c=c, g=g, g2=g2, i=sim.disk_id(int(i)), j=sim.disk_id(int(j)), f=f, dt_ok=dt_ok, scaling=scaling,
                   change="opened the gap" if opened else "closed the gap",
                   which="the new gap" if opened else "it")
    if status == 7:
        out.update(sim.loop_state.stop_details())
    return out
