"""The paper's quoted numbers beside ours: for each, the recipe, fit and parameter that measure it,
and the comparison (ours ± statistical ± systematic, the paper's value, the deviation in σ).

The paper's numbers (its text and captions, ``../shared/paper``): μ_c ≃ 0.09 for the rigid
non-Brownian reference and ≃ 0.04 for the Brownian system and its analogue; ν ≃ ½ (Eq. 3, all
systems); the high-Pe viscosity diverges as (φ_J − φ)^−2α with 2α ∼ 2 ± 0.5; the zero-shear
pressure as (φ_J − φ)^−2. Where the paper writes ≃ it gives no uncertainty (``paper_err`` 0),
and the deviation uses ours alone. It quotes no number for a(φ) or φ_J (they are in its figures);
those rows give ours with no deviation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from dataclasses import replace

from rheosim.analysis.fits import fits_from
from rheosim.analysis.rheology import pm


@dataclass(frozen=True)
class Quoted:
    """One number of the paper and where our figures measure it."""

    name: str
    paper: float        # NaN: the paper gives no number
    paper_err: float    # its own uncertainty (0 where it writes ≃)
    words: str          # how the paper states it
    recipe: str
    fit: str            # the fit's label in the recipe's Dataset; ending in "phi=": one row per phi fitted
    param: str

    @property
    def per_phi(self) -> bool:
        return self.fit.endswith("phi=")


_HB_HALF, _HB_FREE = "hb shared mu_c, nu = 1/2", "hb shared mu_c, nu free"
QUOTED = (
    Quoted("mu_c, Brownian", 0.04, 0.0, "mu_c ≃ 0.04", "fig4", f"{_HB_HALF}: brownian", "mu_c"),
    Quoted("mu_c, analogue", 0.04, 0.0, "mu_c ≃ 0.04", "fig4", f"{_HB_HALF}: analogue", "mu_c"),
    Quoted("mu_c, rigid at fixed phi", 0.09, 0.0, "mu_c ≃ 0.09", "fig4", "hb nu = 1/2: rigid", "mu_c"),
    Quoted("mu_c, rigid under imposed P", 0.09, 0.0, "mu_c ≃ 0.09", "fig4", "hb nu = 1/2: rigid_pressure", "mu_c"),
    Quoted("nu, Brownian", 0.5, 0.0, "nu ≃ 0.5", "fig4", f"{_HB_FREE}: brownian", "nu"),
    Quoted("nu, analogue", 0.5, 0.0, "nu ≃ 0.5", "fig4", f"{_HB_FREE}: analogue", "nu"),
    Quoted("nu, rigid at fixed phi", 0.5, 0.0, "nu ≃ 0.5", "fig4", "hb nu free: rigid", "nu"),
    Quoted("nu, rigid under imposed P", 0.5, 0.0, "nu ≃ 0.5", "fig4", "hb nu free: rigid_pressure", "nu"),
    Quoted("a, Brownian", math.nan, 0.0, "Fig. 4c", "fig4", "hb nu = 1/2: brownian phi=", "a"),
    Quoted("a, analogue", math.nan, 0.0, "Fig. 4c", "fig4", "hb nu = 1/2: analogue phi=", "a"),
    Quoted("eta_H exponent 2 alpha", 2.0, 0.5, "2 alpha ∼ 2 ± 0.5", "fig3", "eta_H divergence (beta free)", "beta"),
    Quoted("eta_H exponent 2 alpha", 2.0, 0.5, "2 alpha ∼ 2 ± 0.5", "fig1", "eta_H divergence (beta free)", "beta"),
    Quoted("phi_J from eta_H (beta = 2)", math.nan, 0.0, "Figs. 1b, 3", "fig3", "eta_H divergence (beta = 2)", "phi_J"),
    # the inset's protocol is most likely the lowest sheared Pe (fig5's docstring): that first, the
    # unsheared P0 (which follows the hard-disk fluid, not a divergence at phi_J) beside it
    Quoted("P exponent at the lowest Pe, Brownian", 2.0, 0.0, "P0 ∝ (phi_J - phi)^-2", "fig5",
           "lowest-Pe P divergence, phi >= 0.73 (beta free): brownian", "beta"),
    Quoted("P0 exponent unsheared, Brownian", 2.0, 0.0, "P0 ∝ (phi_J - phi)^-2", "fig5",
           "P0 divergence (beta free): brownian", "beta"),
    Quoted("phi_J from P0 unsheared, Brownian (beta = 2)", math.nan, 0.0, "Fig. 5 inset", "fig5",
           "P0 divergence (beta = 2): brownian", "phi_J"),
)


@dataclass(frozen=True)
class Row:
    """Ours against the paper: ``deviation`` = (value − paper)/hypot(error, systematic, paper_err)
    (NaN where the paper gives no number or ours is missing); ``systematic`` NaN: not estimated,
    and then left out of the deviation (the line says so)."""

    quoted: Quoted
    value: float
    error: float
    systematic: float
    deviation: float
    why: str = ""       # why ours is missing

    @property
    def combined(self) -> float:
        sys_ = self.systematic if math.isfinite(self.systematic) else 0.0
        return math.hypot(self.error, sys_, self.quoted.paper_err)


def expanded(labels: list[str], recipe: str) -> list[Quoted]:
    """The quoted numbers of ``recipe``, a per-phi one once for each phi among the fit ``labels``
    (none if there is none)."""
    out = []
    for q in QUOTED:
        if q.recipe != recipe:
            continue
        if q.per_phi:
            out += [replace(q, name=f"{q.name} phi = {lab[len(q.fit):]}", fit=lab) for lab in labels
                    if lab.startswith(q.fit)]
        else:
            out.append(q)
    return out


def rows(data, recipe: str) -> list[Row]:
    """The comparison rows of ``recipe`` from its analysed Dataset (the fits it stored)."""
    out = []
    fits = {f.label: f for f in fits_from(data)}
    for q in expanded(list(fits), recipe):
        f = fits.get(q.fit)
        if f is None or not f.ok or q.param not in f.params:
            why = "not fitted" if f is None else (f.message if not f.ok else f"no {q.param}")
            out.append(Row(q, math.nan, math.nan, math.nan, math.nan, why))
            continue
        value, err = f.params[q.param], f.errors.get(q.param, math.nan)
        sys_ = f.systematic.get(q.param, math.nan)
        row = Row(q, value, err, sys_, math.nan)
        if math.isfinite(q.paper) and row.combined > 0:
            row = Row(q, value, err, sys_, (value - q.paper) / row.combined)
        out.append(row)
    return out


def lines(data, recipe: str) -> list[str]:
    """The table's block: one line per quoted number."""
    out = ["Against the paper (ours ± statistical, systematic from the points' own; deviation in combined sigma):"]
    for r in rows(data, recipe):
        q = r.quoted
        if not math.isfinite(r.value):
            out.append(f"  {q.name:36s} missing ({r.why})")
            continue
        sys_ = f"sys {r.systematic:.2g}" if math.isfinite(r.systematic) else "sys not estimated"
        paper = f"paper {q.words}" if math.isfinite(q.paper) else f"paper: no number ({q.words})"
        dev = f", {r.deviation:+.1f} sigma" if math.isfinite(r.deviation) else ""
        out.append(f"  {q.name:36s} {pm(r.value, r.error)} ({sys_}); {paper}{dev}")
    return out
