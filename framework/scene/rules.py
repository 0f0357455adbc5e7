"""Rules a scene is held to before it runs: the time step (stiffness and strain bounds), the
gap-closure check it needs, and what its observers need from its boundary."""
from __future__ import annotations

from rheosim.core.components import Context
from rheosim.core.registry import components
from rheosim.scene.specs import SpecError


def choose_dt(sim, ctx: Context, zeta_min: float) -> float:
    """The time step: integrator.dt, or dt_fraction zeta/k; refused above the stiffness and strain bounds."""
    integ = sim.spec.integrator
    stiff = [(p.kind, p.stiffness(ctx)) for p in sim.spec.potentials]
    unbounded = [k for k, s in stiff if s is None]
    kmax = max((s for _, s in stiff if s is not None), default=0.0)
    if integ.dt is not None:
        dt = float(integ.dt)
    elif unbounded:
        raise SpecError(f"integrator.dt: potential {unbounded[0]!r} has no bounded stiffness; "
                        "give integrator.dt explicitly")
    else:
        dt = integ.dt_fraction * zeta_min / kmax
    bound = float(sim.spec.run.max_dt_stiffness)
    if kmax > 0 and dt * kmax / zeta_min > bound and not sim.adaptive:  # adaptive: the controller keeps it stable
        field = "integrator.dt" if integ.dt is not None else "integrator.dt_fraction"
        raise SpecError(
            f"{field}: dt = {dt:.3g} is too large for the stiffness k = {kmax:.3g}: dt k/zeta = "
            f"{dt * kmax / zeta_min:.3g} > run.max_dt_stiffness = {bound:g} (a dense packing goes unstable "
            f"above about 0.35, a contact pair overshoots above 0.5); the largest stable dt is about "
            f"{bound * zeta_min / kmax:.3g}, the paper's (dt_fraction 0.05) {0.05 * zeta_min / kmax:.3g}; "
            f"or use the adaptive_heun integrator")
    if sim.gamma_dot * dt > 0.01:
        raise SpecError(
            f"integrator.dt = {dt:.3g}: the strain per step gamma_dot dt = {sim.gamma_dot * dt:.3g} "
            f"exceeds 0.01; lower integrator.dt (at most {0.01 / sim.gamma_dot:.3g}) or the shear rate")
    return dt


def gap_closure(spec, ctx: Context) -> float | None:
    """The largest closure fraction a step may make (run.max_gap_closure), None when unchecked.

    "auto": 0.5 when a potential is unbounded at contact (stiffness None, e.g. entropic_log),
    which needs that step control (SPEC 1), else unchecked. Only pairs within the potentials'
    reach are checked (a force acts there); with reach 0 (contact forces) a number is refused."""
    value = getattr(spec.run, "max_gap_closure", "auto")
    reach = max(p.reach(ctx) for p in spec.potentials)
    if value == "auto":
        unbounded = any(p.stiffness(ctx) is None for p in spec.potentials)
        return 0.5 if unbounded and reach > 0 else None
    if value is None or value == "off":
        return None
    if not reach > 0:
        raise SpecError("run.max_gap_closure: the potentials act only in overlap (reach 0, e.g. harmonic), "
                        "so every contact that forms closes its gap entirely; the check is for potentials "
                        "acting across a gap (entropic ones): set it to 'off'")
    if float(value) >= 1.0 and spec.integrator.adaptive:
        raise SpecError("run.max_gap_closure = 1 lets a gap close entirely, which the adaptive integrator's "
                        "forward test cannot scale its step to (it aims at the fraction itself): give a "
                        "fraction below 1, e.g. 0.5")
    return float(value)


def check_boundary_needs(sim) -> None:
    """Refuse what walls moving in y do not support, and observers that need them."""
    if sim.moving_walls and sim.adaptive:
        raise SpecError(f"boundary.kind = {sim.spec.boundary.kind!r}: the walls move in y by an explicit "
                        "step of their own, which the adaptive integrator does not take; use a fixed-step "
                        "integrator (euler_maruyama, heun, leimkuhler_matthews)")
    provided = set(sim.spec.boundary.provides)
    for obs in sim.spec.observers:
        missing = [n for n in obs.needs if n not in provided]
        if missing:
            others = sorted(k for k, cls in components("boundary").items() if set(missing) <= set(cls.provides))
            raise SpecError(f"observers: {obs.kind} reads {', '.join(missing)}, which the boundary "
                            f"{sim.spec.boundary.kind!r} does not provide"
                            + (f" (boundaries that do: {', '.join(others)})" if others else ""))
