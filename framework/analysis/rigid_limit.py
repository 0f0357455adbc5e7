"""The rigid limit k_n -> infinity of a soft-contact observable, from runs at several stiffnesses.

A law q(k) = q_inf + c g(k) is fitted by weighted least squares to means q_i +- s_i measured
at stiffnesses k_i (any units; only ratios matter):

* ``"sqrt"``:    g = k^(-1/2), thermal contacts (the overlap of a Brownian contact is ~ sqrt(kT/k));
* ``"inverse"``: g = 1/k, athermal contacts (the overlap of a contact carrying a force F is F/k);
* ``"dense"``:   g = k^(-0.4), the hard-disk collision step's dt bias in dense states (exponent
  measured 0.39-0.40 +- 0.03 at phi = 0.6 and 0.7: docs/hard_disks.md), fitted in k = 1/dt;
* ``"power"``:   g = k^(-a) with the exponent a fitted too (the check of the others).

The fit says whether its law holds (chi^2 and its p-value; for a stated law, the free exponent
against the stated one) and gives each stiffness its systematic error q(k) - q_inf with the
error of that difference. Nothing is tuned: a law that fails says so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

EXPONENTS = {"sqrt": 0.5, "inverse": 1.0, "dense": 0.4}


@dataclass
class RigidLimit:
    law: str
    q_inf: float
    q_inf_err: float
    c: float
    c_err: float
    exponent: float
    exponent_err: float       # 0 for a stated law
    chi2: float
    dof: int
    p_value: float            # of chi^2 with dof degrees of freedom (nan when dof = 0)
    cov: np.ndarray = field(repr=False, default=None)

    def shift(self, k: float) -> tuple[float, float]:
        """q(k) - q_inf and its standard error (from the fit's covariance)."""
        g = k ** -self.exponent
        if self.law == "power":
            jac = np.array([0.0, g, -self.c * g * math.log(k)])
        else:
            jac = np.array([0.0, g])
        return self.c * g, float(math.sqrt(max(jac @ self.cov @ jac, 0.0)))

    def relative_shift(self, k: float) -> tuple[float, float]:
        """(q(k) - q_inf)/q_inf and its error (q_inf's error included)."""
        d, de = self.shift(k)
        rel = d / self.q_inf
        return rel, abs(rel) * math.hypot(de / d if d else 0.0, self.q_inf_err / self.q_inf)


def fit_rigid_limit(k, q, q_err, law: str = "sqrt") -> RigidLimit:
    """Fit q(k) = q_inf + c k^-a (a = 1/2 for 'sqrt', 1 for 'inverse', 0.4 for 'dense', free for 'power')."""
    k, q, s = (np.asarray(v, dtype=float) for v in (k, q, q_err))
    if law not in EXPONENTS and law != "power":
        raise ValueError(f"law must be one of {sorted(EXPONENTS) + ['power']}, got {law!r}")
    npar = 3 if law == "power" else 2
    if k.size < npar or np.any(s <= 0) or np.any(k <= 0):
        raise ValueError(f"{law}: need at least {npar} points with positive stiffness and error bars")
    if law == "power":
        def model(kk, q0, c, a):
            return q0 + c * kk ** -a
        a0 = 0.5
        lin = fit_rigid_limit(k, q, s, "sqrt")
        p0 = [lin.q_inf, lin.c, a0]
        popt, pcov = optimize.curve_fit(model, k, q, p0=p0, sigma=s, absolute_sigma=True, maxfev=20000)
        q0, c, a = popt
        resid = (q - model(k, *popt)) / s
        a_err = float(math.sqrt(pcov[2, 2]))
    else:
        a = EXPONENTS[law]
        g = k ** -a
        w = 1.0 / s
        design = np.stack([np.ones_like(g), g], axis=1) * w[:, None]
        coef, *_ = np.linalg.lstsq(design, q * w, rcond=None)
        pcov = np.linalg.inv(design.T @ design)
        q0, c = coef
        resid = (q - (q0 + c * g)) / s
        a_err = 0.0
    chi2 = float(np.sum(resid ** 2))
    dof = int(k.size - npar)
    p = float(stats.chi2.sf(chi2, dof)) if dof > 0 else math.nan
    return RigidLimit(law, float(q0), float(math.sqrt(pcov[0, 0])), float(c), float(math.sqrt(pcov[1, 1])),
                      float(a), a_err, chi2, dof, p, np.asarray(pcov))


def fit_dt_limit(dt, q, q_err, law: str = "sqrt") -> RigidLimit:
    """The limit dt -> 0 of q(dt) = q_0 + c dt^a, the same fit in the variable 1/dt (a = 1/2 for
    'sqrt': the hard-disk collision step's bias; 0.4 for 'dense'; 1 for 'inverse'; free for
    'power'); ``q_inf`` is q_0."""
    return fit_rigid_limit(1.0 / np.asarray(dt, dtype=float), q, q_err, law)


__all__ = ["RigidLimit", "fit_dt_limit", "fit_rigid_limit"]
