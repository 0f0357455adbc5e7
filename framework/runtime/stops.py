"""Why a run stopped: the messages of the loop's stop codes (each naming the cause and what to
change), and the numbers that fill them."""
from __future__ import annotations

import math

from rheosim.core.loop_interface import STOPS, Stop

# the message of each stop code (the table in loop_interface)
STATUS_MESSAGES = {int(code): info.message for code, info in STOPS.items() if code != Stop.LIST_FULL}
# prefixed to messages 2 and 7 when the state kept (where the chunk started) already has an infinite force
START_OVERLAP = ("the state at step {step} already has a pair at or inside contact under a potential unbounded "
                 "there (an infinite force): start from a state without overlaps (a scene's own random packing "
                 "opens every contact for such a potential in a periodic box; a given state, or a packing between "
                 "walls, leaves overlaps below 1 %: relax it under generalized_entropic first)")


def status_details(sim, status: int) -> dict:
    """Fields of the status messages: the dt remedy, and those of the status-6 and status-7 messages."""
    explicit = sim.spec.integrator.dt is not None
    out = {"lower_dt": f"lower integrator.{'dt' if explicit else 'dt_fraction'} (now dt = {sim.dt:.3g})",
           "or_kn": " or raise k_n consistently" if any(p.stiffness_field for p in sim.spec.potentials) else ""}
    if status == Stop.GAP:
        c, g, g2, i, j = (float(v) for v in sim.gap_diagnostics)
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
    if status in (Stop.ADAPTIVE_MIN_DT, Stop.COLLISIONS):
        out.update(sim.loop_state.stop_details())
    return out
