"""The contact stiffness as a systematic error: how far a soft-contact observable at k_n = r P lies
from its rigid limit k_n -> infinity, read from the stiffness study (docs/accuracy.md, "The rigid
limit"; docs/examples/stiffness_study.py).

The study ran corners (system, phi, Pe) at k_n/P = 1e2 ... 3e4 and fitted each observable's limit
with a stated law (Brownian contacts: q_inf + c (kT/k_n)^1/2; analogue and rigid: q_inf + c/k_n).
Its table (``stiffness_shifts.json`` beside this module, written by ``stiffness_study.py summary``)
keeps per corner and observable the relative shift s(r) = (q(r) - q_inf)/q_inf and its error at
each ratio run, with the law and its p-value.

A point (system, phi, Pe, r) takes the nearest studied corner of its own system: phi within
:data:`PHI_TOL`, Pe within :data:`PE_DECADES` decades (nearest in phi first, then in log Pe). Its
shift is interpolated linearly in log r between the ratios run, extrapolated beyond the stiffest
with the law's exponent (s ~ r^-1/2 or r^-1), and not estimated below the softest. The systematic
error is |q| sqrt(s^2 + s_err^2): the bias with its own uncertainty. It is an estimate in a
neighbourhood of the corners run, and says which corner it comes from; where none is near, or the
scene is not one the study ran (another potential or boundary than the table's ``meta.scenes``),
it is NaN with the reason.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

from rheosim.core.components import system_label

TABLE = Path(__file__).with_name("stiffness_shifts.json")
PHI_TOL = 0.05        # a corner serves points within this packing fraction of its own
PE_DECADES = 1.0      # ... and within this many decades of its Pe
EXPONENTS = {"sqrt": 0.5, "inverse": 1.0}
# the observables a point stores with a systematic twin, and the study observable whose shift they take
# (J = eta_f gammadot / P: to first order its relative shift is P's, reversed, and its magnitude is kept)
OBSERVABLES = {"tau": "tau", "P": "P", "mu": "mu", "eta": "eta", "J": "P"}


@dataclass(frozen=True)
class Shift:
    """The relative shift s = (q(r) - q_inf)/q_inf of one observable at one point, or why there is none."""

    rel: float
    err: float
    corner: str        # "brownian phi=0.82 Pe=0.1" (empty when none serves)
    note: str          # how it was obtained, or why it is NaN

    def systematic(self, value: float) -> float:
        """|value| sqrt(s^2 + s_err^2) (NaN without an estimate)."""
        return abs(value) * math.hypot(self.rel, self.err)


def shift_table(study: dict) -> dict:
    """The compact table of :data:`TABLE` from the study's record (docs/stiffness_study.json):
    per corner and observable the ratios run (k_n/P as reached), the shifts and their errors."""
    ratio = {(p["system"], p["phi"], p["Pe"], p["kn_over_P_target"]): p["kn_over_P"] for p in study["points"]}
    rows = []
    for f in study["fits"]:
        shifts = sorted((ratio[(f["system"], f["phi"], f["Pe"], s["kn_over_P_target"])], s["rel_shift"],
                         s["rel_shift_err"]) for s in f["shifts"])
        rows.append({"system": f["system"], "phi": f["phi"], "Pe": f["Pe"], "observable": f["observable"],
                     "law": f["law"], "p_value": f["p_value"], "ratio": [s[0] for s in shifts],
                     "rel_shift": [s[1] for s in shifts], "rel_shift_err": [s[2] for s in shifts]})
    meta = {k: study["meta"][k] for k in ("n", "strain", "seed", "integrator", "dt_fraction", "eps_c", "scenes")}
    return {"meta": {**meta, "source": "docs/stiffness_study.json"}, "corners": rows}


@functools.lru_cache(maxsize=4)
def load_table(path: str | None = None) -> dict:
    p = Path(path) if path else TABLE
    return json.loads(p.read_text()) if p.exists() else {"meta": {}, "corners": []}


def _interpolate(row: dict, r: float) -> tuple[float, float, str]:
    rs, ss, es = row["ratio"], row["rel_shift"], row["rel_shift_err"]
    if r < rs[0] * (1 - 1e-9):
        return math.nan, math.nan, f"k_n/P = {r:.3g} is below the softest ratio run ({rs[0]:.3g})"
    if r >= rs[-1]:
        a = EXPONENTS[row["law"]]
        f = (r / rs[-1]) ** -a
        return ss[-1] * f, es[-1] * f, f"extrapolated from k_n/P = {rs[-1]:.3g} with the {row['law']} law"
    k = next(i for i in range(1, len(rs)) if r < rs[i])
    t = math.log(r / rs[k - 1]) / math.log(rs[k] / rs[k - 1])
    return (ss[k - 1] + t * (ss[k] - ss[k - 1]), es[k - 1] + t * (es[k] - es[k - 1]),
            f"interpolated between k_n/P = {rs[k - 1]:.3g} and {rs[k]:.3g}")


def relative_shift(system: str, phi: float, pe: float, ratio: float, observable: str,
                   table: dict | None = None) -> Shift:
    """The shift of ``observable`` (a key of :data:`OBSERVABLES`) at k_n/P = ``ratio``."""
    table = table or load_table()
    quantity = OBSERVABLES.get(observable)
    rows = [c for c in table["corners"] if c["system"] == system and c["observable"] == quantity
            and abs(c["phi"] - phi) <= PHI_TOL + 1e-12 and pe > 0
            and abs(math.log10(pe / c["Pe"])) <= PE_DECADES + 1e-12]
    if quantity is None or not rows:
        return Shift(math.nan, math.nan, "", f"no studied {system} corner within phi +- {PHI_TOL} and "
                     f"{PE_DECADES:g} decade of Pe = {pe:g} for {observable}")
    row = min(rows, key=lambda c: (round(abs(c["phi"] - phi), 9), abs(math.log10(pe / c["Pe"]))))
    rel, err, how = _interpolate(row, ratio)
    corner = f"{system} phi={row['phi']:g} Pe={row['Pe']:g}"
    law = f"{row['law']} law, p = {row['p_value']:.2g}"
    return Shift(rel, err, corner, f"{how} at the corner {corner} ({law})")


def scene_system(spec, table: dict | None = None) -> tuple[str | None, str]:
    """The study system a scene is (brownian, analogue, rigid), or None and why it is none: its
    potentials and boundary must be those the study ran for that system (the table's
    ``meta.scenes``, written by the study script)."""
    table = table or load_table()
    system = system_label(spec.noise.family if spec.noise is not None else None, (p.family for p in spec.potentials))
    ran = table["meta"].get("scenes", {}).get(system)
    if ran is None:
        return None, f"the stiffness table has no {system} scene"
    kinds = [p.kind for p in spec.potentials]
    if spec.boundary.kind != ran["boundary"]:
        return None, f"the study ran {system} disks in {ran['boundary']!r} cells, not {spec.boundary.kind!r}"
    if kinds != ran["potentials"]:
        return None, f"the study ran {system} disks with the potentials {ran['potentials']}, not {kinds}"
    return system, ""


def point_systematics(spec, values: dict[str, float], kn: float) -> dict[str, tuple[float, str]]:
    """name -> (systematic error, note) for each name of :data:`OBSERVABLES` in ``values``, at the
    point's stiffness ``kn`` and its measured P (``values["P"]``)."""
    names = [n for n in OBSERVABLES if n in values]
    if not any(pot.stiffness_field for pot in spec.potentials):  # a hard core (or no k_n): no soft contact
        return {n: (math.nan, "no contact stiffness k_n in the scene (a hard core): no stiffness bias")
                for n in names}
    system, why = scene_system(spec)
    p = values.get("P", math.nan)
    if system is not None and not (kn > 0 and p > 0):
        system, why = None, "no positive k_n and P to set k_n/P"
    if system is None:
        return {n: (math.nan, why) for n in names}
    s = spec.system
    pe = s.gamma_dot if system == "rigid" else s.peclet  # the rigid corners' label is the shear rate
    ratio = kn / p
    out = {}
    for n in names:
        sh = relative_shift(system, s.phi, pe, ratio, n)
        out[n] = (sh.systematic(values[n]), f"k_n/P = {ratio:.3g}: {sh.note}")
    return out
