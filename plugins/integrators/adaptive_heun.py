"""Adaptive stochastic Heun: an embedded Heun-Euler pair with step-size control and unbiased noise.

Each attempt of size h (u(r) = gamma_dot y e_x + F(r)/zeta, dW the noise over [t, t + h]):

    r_euler = r_n + h u(r_n) + dW                                (the predictor)
    r_heun  = r_n + (h/2) [u(r_n) + u(r_euler)] + dW             (the step, if accepted)
    E       = max_i |r_heun,i - r_euler,i| / tolerance           (= (h/2) |u(r_euler) - u(r_n)|)

is accepted when E <= 1 and otherwise rejected and retried with a smaller h; after an
accepted attempt the next h is h * clip(0.9 E^-1/2, 0.2, 2) (growth capped at 1 right after
a rejection), within [dt_min, dt]. The noise is not redrawn on rejection: the increments are
those of one Brownian path, sampled lazily (rejection sampling with memory: C. Rackauckas and
Q. Nie, Discrete Contin. Dyn. Syst. B 22, 2731 (2017); applied to Brownian dynamics by
F. Sammüller and M. Schmidt, J. Chem. Phys. 154, 2021, "Adaptive Brownian dynamics"). A
rejected attempt's increment is split at the new h with a Brownian bridge
(W(a) | W(L) ~ N(a W(L)/L, a (L - a)/L)); the part not yet used waits, per disk, on a stack
and is consumed first by the next attempts (whole pieces summed, the last one bridged again);
fresh increments beyond the stack are drawn from the counter-based generator keyed by a draw
counter (not by the step), which persists with the run. So the accepted increments are exact
increments of one Wiener process whatever the rejections: no bias towards "easy" noise.

The schedule (see :class:`rheosim.core.components.Integrator`): ``dt`` is the macro step, the
largest step and the clock. A sub-step never crosses a multiple of dt, so observers sample
on that grid (at the macro step's start; a time-averaged one, the stress, over its sub-steps),
``run(steps=n)`` advances the time by n dt and chunks end on that grid: a run does not
depend on its chunking, bitwise. The strain and the Lees-Edwards offset advance by
gamma_dot h per accepted sub-step. The stack is empty at every multiple of dt; what persists
between chunks is the proposed h, the draw counter and the counts of accepted and rejected
attempts (``Simulation.integrator_stats``).

Order and cost: the accepted step is stochastic Heun (weak 2 for additive noise and smooth
forces, deterministic 2); the error estimate is that of Euler, O(h^2) deterministic,
O(h^3/2) with noise. 2 pair-force passes per attempt (the first is reused after a rejection,
so a rejection costs 1), plus one noise batch per fresh draw or bridge split.
"""
from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from rheosim.core.components import Integrator
from rheosim.core.loop_interface import DIFFERENCE_ERROR
from rheosim.core.registry import register

from rheosim.plugins.integrators.heun import Heun


@register
class AdaptiveHeun(Integrator):
    """Heun with an embedded Euler error estimate, rejection sampling with memory for the noise."""

    kind: Literal["adaptive_heun"] = "adaptive_heun"
    weak_order = 2  # its accepted steps are Heun's
    order = ("stochastic Heun steps (weak 2 for additive noise, deterministic 2) with an Euler error "
             "estimate; 2 force evaluations per attempt (1 per rejected retry), rejections retried smaller")
    force_evaluations = 2
    adaptive = True
    error_code = DIFFERENCE_ERROR  # |r_heun - r_euler|^2 per disk (the framework's sub-stepping loop runs it)
    safety: ClassVar[float] = 0.9
    factor_min: ClassVar[float] = 0.2
    factor_max: ClassVar[float] = 2.0
    error_exponent: ClassVar[float] = 0.5  # 1/2: the deterministic order of Euler's local error
    displacement = Heun.displacement  # the embedded pair: Euler predictor, Heun corrector
    corrector = Heun.corrector
    dt: float | None = Field(
        None, gt=0,
        description="macro step [time]: the largest sub-step and the clock of the schedule (observers' every, "
                    "run steps and chunks count macro steps); default dt_fraction * zeta/k",
    )
    tolerance: float = Field(
        1.0e-3, gt=0, le=1.0,
        description="largest accepted local error estimate max_i |r_heun - r_euler| per sub-step [d]",
    )
    dt_min: float | None = Field(
        None, gt=0,
        description="smallest sub-step [time]: a rejection below it stops the run; default 1e-9 dt (a gap g "
                    "under a 1/h force needs sub-steps of about zeta g^2/(2 kT))",
    )
    dt_initial: float | None = Field(
        None, gt=0, description="first sub-step attempted [time]; default dt (the controller adapts it)"
    )
