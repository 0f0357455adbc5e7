"""The systems and the sweeps the figure recipes share, and their parameters per mode.

The three systems (SPEC 1):

* ``brownian``: harmonic contacts plus Brownian noise (kT = 1);
* ``analogue``: the generalized entropic potential (kT = 1 sets its scale), no noise;
* ``rigid``: harmonic contacts, no noise: the non-Brownian rigid reference. Its ``Pe`` label
  is the shear rate, gamma_dot = Pe kT (kT = 1), see docs/sweeps.md. ``rigid_pressure`` is the
  same system between walls under an imposed P = 1, so that its label is J itself.

Every sheared sweep runs under Lees-Edwards shear with the stiffness rule k_n = 10^4 P
(``[stiffness] kn_over_P``, calibrated per point by short runs; dt = dt_fraction zeta/k_n follows),
except the Brownian points at Pe <= 1 in modes with ``hard_dts`` (full, smoke): hard disks
(``hard_core`` + ``heyes_melrose``) at three dt, one sweep each, taken to dt -> 0 by
figure_data.grid (docs/figures.md, "Hard disks at Pe <= 1"). The unsheared sweeps of those modes
run at the rigid limit too: the Green-Kubo points (brownian_gk) and Figs. 5 and 6's zero-shear
scenes as hard disks under ``heyes_melrose_bridge``, the analogue in its k_n -> infinity form.

The cut-off of the analogue. The paper's Figs. 2, 4 and 5 use an analogue whose results "are
independent of eps_c provided eps_c > d/10" (its intermediate regime is then not interrupted at
small Pe, which is why mu_c is fitted on it); only Fig. 6 uses eps_c = 0.055 d, where the
analogue gains a low-Pe Newtonian plateau. Hence two values: EPS_C_LONG for Figs. 2, 4, 5 and
EPS_C_FIG6 for Fig. 6. EPS_C_LONG = 0.1 d is chosen by the scan of docs/validation.md ("The
analogue's cut-off"): above d/10 the low-Pe pressure at phi = 0.73 still rises with eps_c, and
0.1 d is the value whose P matches the Brownian one there (within 6 % at Pe = 0.01-1 and
phi = 0.73, 4 % at Pe = 0.1 and 0.82; 0.15 d is 14-15 % high at phi = 0.73), with no low-Pe
plateau down to Pe = 0.01.

Shared sweeps (a store holds each under its key, so figures run into one store share them):

=================  =========================================  ===================
key                points                                     used by
=================  =========================================  ===================
brownian_pair      brownian x PHI_PAIR (0.73, 0.82) x Pe       fig 1, 2, 3, 4, 5, 6
analogue_pair      analogue (eps_c = EPS_C_LONG) x PHI_PAIR    fig 2, 4, 5
brownian_map       brownian x other phi x Pe                   fig 1, 2, 3, 6
rigid              rigid x phi, at one shear rate              fig 4
rigid_pressure     rigid x J, imposed P between walls          fig 4
brownian_gk_<phi>  brownian at Pe = 0, Green-Kubo eta_B         fig 1, 3
=================  =========================================  ===================

A Pe scan is stored as two sweeps, ``<key>_lowpe`` (Pe <= 1) and ``<key>_highpe`` (Pe > 1),
which start the stiffness calibration from different k_n and sample the stress at different
intervals (see :func:`sheared_base`), or, for a hard-disk Brownian scan, as ``<key>_lowpe_hd<i>``
(one per dt) and ``<key>_highpe``; figure_data.grid joins them along Pe. In the modes with
``analogue_limit`` the analogue's ``_lowpe`` sweep runs its rigid limit (:func:`analogue_limit_base`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from rheosim.scene.sweep import parse_sweep

EPS_C_LONG = 0.1     # d: the analogue of Figs. 2, 4, 5 (docs/validation.md, "The analogue's cut-off")
EPS_C_FIG6 = 0.055   # d: the analogue of Fig. 6 (paper: eps_c = 0.055 d at phi = 0.73)

# The paper's numbers, quoted in the tables (not used by any fit)
PAPER = {
    "mu_c_rigid": "mu_c ~ 0.09 (rigid non-Brownian reference)",
    "mu_c_thermal": "mu_c ~ 0.04 (Brownian and analogue), independent of phi",
    "nu": "nu ~ 1/2",
    "eta_H": "eta_H ~ (phi_J - phi)^-2 (exponent 2 +- 0.5)",
    "P0": "zero-shear P ~ (phi_J - phi)^-2",
    "eps_c": "eps_c(0.73) ~ 0.055 d; viscosity and g(h) routes agree",
}


@dataclass(frozen=True)
class Params:
    """The parameters of the shared sweeps in one mode."""

    n: int                              # mobile disks
    pe: tuple[float, ...]               # Pe grid of the sheared Brownian and analogue sweeps
    phi_pair: tuple[float, ...]         # the paper's two phi (Figs. 2a, 4, 5)
    phi_map: tuple[float, ...]          # further Brownian phi (regime map, plateaus)
    phi_rigid: tuple[float, ...]        # the rigid reference, one point per phi
    rigid_pe: float                     # its shear-rate label (gamma_dot = Pe kT)
    equilibration_strain: float         # discarded strain before the production
    strain: float                       # production strain
    stiffness: dict = field(default_factory=dict)   # the [stiffness] table (k_n = 1e4 P rule)
    j_pressure: tuple[float, ...] = ()  # the rigid reference under an imposed P = 1: J = gamma_dot
    pressure_settle_strain: float = 1.0  # extra equilibration for the gap (~ J zeta n Ly dLy / 8)
    kn_start: float = 1.0e5             # k_n the calibration starts from [kT/d^2], Pe <= 1
    stress_every: int = 200             # steps between stress samples, Pe <= 1
    kn_start_high: float = 1.0e6        # the same for Pe > 1 (k_n ends near 1e4 P, P grows with Pe)
    stress_every_high: int = 20
    chunk: int = 50_000                 # steps per compiled call
    seed: int = 1
    gk_phi: tuple[float, ...] = ()      # the Green-Kubo eta_B runs at Pe = 0 (brownian_gk)
    gk_time: float = 1000.0             # their production [eta_f d^3/kT]
    gk_equilibration: float = 50.0      # discarded before it [eta_f d^3/kT]
    # a Green-Kubo point's most particle-steps (n times its equilibration and production steps): a
    # longer run is split into the fewest independent replicas (seeds seed, seed + 1, ...) that keep
    # each under it, each with the whole equilibration and an equal part of the production, pooled
    # into one C(t) by figure_data.gk_grid (None: one run whatever its length)
    gk_replica_particle_steps: float | None = None
    # phi -> production, and equilibration, where they are not gk_time and gk_equilibration (a phi
    # above the least tabulated one must be tabulated: gk_time, gk_equilibration)
    gk_time_at: dict = field(default_factory=dict)
    gk_equilibration_at: dict = field(default_factory=dict)
    # the Green-Kubo points as hard disks: hard_core kept by heyes_melrose_bridge at this dt [eta_f
    # d^3/kT], no stiffness, the correlator sampled at every step (the collisional stress is one
    # step's impulse: docs/validation.md, "Green-Kubo with hard disks"); None keeps harmonic contacts
    # at k_n = kn_zero_shear(phi) under Euler-Maruyama
    gk_hard_dt: float | None = None
    gk_checkpoint_every: int | None = None  # their run.checkpoint_every [steps] (None: checkpoint_every)
    # the Pe scans' points stop at this target error ([precision]: run.strain is then the least
    # production) and start from their higher-Pe neighbour's final state ([continuation]), which
    # discards continuation_strain (None: every point starts fresh)
    precision: dict | None = None
    continuation_strain: float | None = None
    # run.checkpoint_every: a point of hours checkpoints every this many steps, so that a sweep killed
    # (or a batch job's wall time ending) loses at most that much of it (None: no checkpoints)
    checkpoint_every: int | None = None
    # the Brownian Pe scans' points at Pe <= 1 as hard disks (hard_core + heyes_melrose, no
    # stiffness) at these dt [eta_f d^3/kT], one sweep each, stored at their limit dt -> 0
    # (figure_data.grid); () keeps soft contacts at k_n = 1e4 P there. Pe > 1 stays soft (the
    # collision step is validated at Pe = 0.1 and 1: docs/validation.md, "Brownian hard disks")
    hard_dts: tuple[float, ...] = ()
    # the finer dts (hard_dts[1:]) run only at Pe >= this; a point below runs at hard_dts[0] alone and
    # takes its dt bias as a ratio from the lowest laddered Pe of its phi (figure_data._transfer_bias;
    # docs/hard_disk_bias_transfer.json: the bias is flat in Pe there). 0: every point laddered
    hard_ladder_min_pe: float = 0.0
    hard_sample_time: float = 0.05      # time between their stress samples [eta_f d^3/kT]
    # the analogue's Pe <= 1 points at its rigid limit: entropic_log in its generalized_limit form
    # (generalized_entropic at k_n -> infinity) under adaptive_heun, no stiffness (analogue_limit_base;
    # docs/accuracy.md, "The analogue at its rigid limit, run directly"); False keeps soft contacts
    # at k_n = 1e4 P there. Pe > 1 stays soft (no saving there: same docs)
    analogue_limit: bool = False
    analogue_macro_dt: float = 1.0e-3   # the adaptive macro step [eta_f d^3/kT]: the largest sub-step
    analogue_tolerance: float = 2.5e-4  # its local error bound [d]
    analogue_sample_time: float = 0.05  # time between stress samples [eta_f d^3/kT]


def _half_decades(lo: int, hi: int) -> tuple[float, ...]:
    """1, 3, 10, 30, ... from 10^lo to 10^hi (the Pe grids)."""
    out = []
    for k in range(lo, hi + 1):
        out.append(float(f"1e{k}"))
        if k < hi:
            out.append(float(f"3e{k}"))
    return tuple(out)


PARAMS = {
    # the paper: N ~ 1e3, k_n = 1e4 P, phi = 0.73 and 0.82, Pe over the three regimes
    "full": Params(n=1000, pe=_half_decades(-3, 2), phi_pair=(0.73, 0.82),
                   phi_map=(0.50, 0.60, 0.65, 0.70, 0.76, 0.79),
                   phi_rigid=(0.60, 0.65, 0.70, 0.74, 0.77, 0.79, 0.80, 0.81, 0.82), rigid_pe=1.0,
                   equilibration_strain=2.0, strain=4.0,
                   stiffness={"kn_over_P": 1.0e4, "tolerance": 0.05, "max_iterations": 6,
                              "strain": 0.5, "equilibration_strain": 0.3},
                   j_pressure=(1e-4, 3e-4, 1e-3, 3e-3, 1e-2), pressure_settle_strain=5.0,
                   stress_every=500, stress_every_high=50,
                   # Green-Kubo as hard disks at dt = 5e-4 (x = D_rel dt (P/nkT)^2 <= 0.022, inside the
                   # range where the bridge's equation of state is exact; for eta, dt = 1e-3 and 5e-4
                   # agree within 1.4 sigma at 9-30 %): production >= 250 times the integral's cut-off
                   # t_gk and equilibration >= 10 t_gk (docs/hard_disk_green_kubo.json, t_gk log-linear
                   # in phi; its error c (t_gk/T)^1/2 with c = 2.9-4.7 expects 12-19 %); phi = 0.82
                   # left out: t_gk ~ 240 would need ~1e5 time units (~10 core-hours at N = 1000)
                   gk_phi=(0.50, 0.60, 0.65, 0.70, 0.73, 0.76, 0.79), gk_time=3000.0, gk_equilibration=200.0,
                   gk_time_at={0.70: 4000.0, 0.73: 6000.0, 0.76: 12000.0, 0.79: 25000.0},
                   gk_equilibration_at={0.76: 400.0, 0.79: 1000.0}, gk_hard_dt=5e-4,
                   # 3e10: about 1.3 h a replica at 160 ns per particle-step (the validation's rate at
                   # phi ~ 0.79; 55 ns at 0.5): phi = 0.79 runs 2 replicas; checkpoints every ~10 min
                   gk_replica_particle_steps=3.0e10, gk_checkpoint_every=5_000_000,
                   precision={"observable": "tau", "rel_error": 0.02, "max_strain": 40.0, "check_strain": 2.0},
                   continuation_strain=1.0, checkpoint_every=50_000_000,  # soft: ~25 min at N = 1000 (~30 ns/disk-step);
                   # hard disks: 1.8 h at phi = 0.73, 5.4 h at 0.82 (127, 390 us a step); in every digest
                   # the dense ladder of the hard-disk validation (phi = 0.82); 0.05: 20 samples per strain at Pe = 1
                   hard_dts=(1e-3, 2.5e-4, 6.25e-5), hard_sample_time=0.05, analogue_limit=True,
                   # the ladder from Pe = 0.01 down to no lower: the relative dt bias at Pe = 3e-3 is
                   # that at 0.01 (docs/hard_disk_bias_transfer.json); Pe = 1e-3 and 3e-3 take it
                   hard_ladder_min_pe=0.01),
    # N = 100, Pe from 0.01 (the low-Pe plateau at phi = 0.73 lies below: not reached),
    # strain 1 after 0.3, a looser calibration: every figure in under 15 minutes on 2 cores
    "quick": Params(n=100, pe=_half_decades(-2, 2), phi_pair=(0.73, 0.82), phi_map=(0.60, 0.67),
                    phi_rigid=(0.68, 0.74, 0.78, 0.80, 0.815), rigid_pe=1.0,
                    equilibration_strain=0.3, strain=1.0,
                    stiffness={"kn_over_P": 1.0e4, "tolerance": 0.15, "max_iterations": 3,
                               "strain": 0.2, "equilibration_strain": 0.1},
                    j_pressure=(3e-4, 1e-3, 3e-3, 1e-2), pressure_settle_strain=1.0,
                    stress_every=200, stress_every_high=20,
                    gk_phi=(0.60, 0.67, 0.73, 0.82), gk_time=1000.0, gk_equilibration=50.0),
    # seconds: tiny N, two points per sweep, a few hundredths of strain (CI)
    "smoke": Params(n=32, pe=(0.3, 3.0), phi_pair=(0.73,), phi_map=(0.65,), phi_rigid=(0.74, 0.78),
                    rigid_pe=1.0, equilibration_strain=0.02, strain=0.1,
                    stiffness={"kn_over_P": 1.0e4, "tolerance": 0.5, "max_iterations": 2,
                               "strain": 0.05, "equilibration_strain": 0.02},
                    j_pressure=(3e-3, 1e-2), pressure_settle_strain=0.02,
                    kn_start=1.0e5, stress_every=5, stress_every_high=5, chunk=20_000,
                    gk_phi=(0.73,), gk_time=1.0, gk_equilibration=0.2,
                    gk_hard_dt=2e-3,  # the full mode's hard-disk Green-Kubo scene, at a coarser dt
                    gk_replica_particle_steps=1.5e4,  # two replicas: the pooled path runs in CI
                    hard_dts=(2e-3, 1e-3, 5e-4), hard_sample_time=0.005,
                    analogue_limit=True, analogue_sample_time=0.005),
}


# ----------------------------------------------------------------------------------- systems
def harmonic(kn: float) -> dict:
    return {"kind": "harmonic", "kn": kn}


def entropic(kn: float, eps_c: float) -> dict:
    return {"kind": "generalized_entropic", "kn": kn, "eps_c": eps_c}


def brownian(p: Params) -> dict:
    """Variant: harmonic contacts (the base's) plus Brownian noise."""
    return {"set": {"noise": {"kind": "brownian"}}}


def analogue(p: Params, eps_c: float, kn: float | None = None) -> dict:
    """Variant: the generalized entropic potential with cut-off eps_c, no noise."""
    return {"set": {"potentials": [entropic(kn or p.kn_start, eps_c)]}}


def hard_disk_base(p: Params, dt: float, n: int | None = None) -> dict:
    """The base scene of a hard-disk Brownian sweep at time step ``dt``: the hard core kept by
    the heyes_melrose collision step, Lees-Edwards shear, no stiffness; the stress sampled every
    hard_sample_time (so at the same times whatever dt)."""
    every = max(1, math.floor(p.hard_sample_time / dt + 0.5))  # half up (round() would take 2.5 to 2)
    return {
        "system": {"n": n or p.n, "phi": p.phi_pair[0], "kT": 1.0, "Pe": 1.0, "seed": p.seed},
        "potentials": [{"kind": "hard_core"}],
        "boundary": {"kind": "lees_edwards"},
        # the first step parts the random packing's overlaps: thousands of sweeps at phi = 0.82
        "integrator": {"kind": "heyes_melrose", "dt": dt, "max_sweeps": 100_000},
        "observers": [{"kind": "stress", "every": every}, {"kind": "contacts", "every": 10 * every}],
        "run": {"equilibration_strain": p.equilibration_strain, "strain": p.strain, "chunk": p.chunk,
                **({"checkpoint_every": p.checkpoint_every} if p.checkpoint_every else {})},
    }


HARD_PART = "lowpe_hd"  # the hard-disk sweeps' keys: <key>_lowpe_hd<i>, i along Params.hard_dts


def analogue_limit_base(p: Params, eps_c: float, n: int | None = None) -> dict:
    """The base scene of the analogue's Pe <= 1 sweep at its rigid limit: entropic_log's
    generalized_limit form (kT/h - kT/r for h < eps_c, generalized_entropic at k_n -> infinity),
    adaptive_heun with macro step analogue_macro_dt and local error bound analogue_tolerance (a
    sub-step closing a gap by more than half is retried smaller: run.max_gap_closure "auto"), no
    stiffness (nothing to calibrate), the stress sampled every analogue_sample_time. The scene's own
    packing opens every contact (Potential.unbounded_at_contact)."""
    every = max(1, math.floor(p.analogue_sample_time / p.analogue_macro_dt + 0.5))
    return {
        "system": {"n": n or p.n, "phi": p.phi_pair[0], "kT": 1.0, "Pe": 1.0, "seed": p.seed},
        "potentials": [{"kind": "entropic_log", "eps_c": eps_c, "form": "generalized_limit"}],
        "boundary": {"kind": "lees_edwards"},
        "integrator": {"kind": "adaptive_heun", "dt": p.analogue_macro_dt, "tolerance": p.analogue_tolerance},
        "observers": [{"kind": "stress", "every": every}, {"kind": "contacts", "every": 10 * every}],
        "run": {"equilibration_strain": p.equilibration_strain, "strain": p.strain, "chunk": p.chunk,
                **({"checkpoint_every": p.checkpoint_every} if p.checkpoint_every else {})},
    }


def at_rest_rigid_limit(name: str, p: Params, phis, eps_c: float, hard_dt: float, equilibration: float,
                        time: float, n: int | None = None, observers=None):
    """An unsheared sweep (Pe = 0) of the Brownian disks and the analogue, both at their rigid
    limit: hard disks under heyes_melrose_bridge at ``hard_dt`` (the base), and the analogue in
    entropic_log's generalized_limit form under adaptive_heun at its macro step
    (analogue_limit_base), each run for ``equilibration`` then ``time`` [eta_f d^3/kT].
    ``observers(dt)``: the observers of a scene at time step dt (default: each base's own)."""
    base = sheared_base(p, n)
    base["system"]["Pe"] = 0.0
    base.pop("stiffness")

    def run(dt):
        return {"equilibration_steps": int(math.ceil(equilibration / dt)), "steps": int(math.ceil(time / dt)),
                "chunk": p.chunk}

    hard = hard_disk_base(p, hard_dt, n)
    base.update(potentials=hard["potentials"], observers=observers(hard_dt) if observers else hard["observers"],
                run=run(hard_dt), integrator={**hard["integrator"], "kind": "heyes_melrose_bridge"})
    limit = analogue_limit_base(p, eps_c, n)
    macro = p.analogue_macro_dt
    # the analogue's integrator table is merged into the base's: its max_sweeps is the bridge's
    analogue = {"set": {"potentials": limit["potentials"], "integrator": limit["integrator"],
                        "observers": observers(macro) if observers else limit["observers"], "run": run(macro)},
                "remove": ["integrator.max_sweeps"]}
    return sweep(name, base, {"brownian": brownian(p), "analogue": analogue},
                 {"system.phi": list(phis), "system.Pe": [0.0]})


def rigid(p: Params) -> dict:
    """Variant: the base as it is (harmonic contacts, no noise)."""
    return {}


def sheared_base(p: Params, n: int | None = None, high_pe: bool = False) -> dict:
    """The base scene of the sheared sweeps: harmonic contacts, Lees-Edwards shear, k_n = 1e4 P.

    ``high_pe``: the calibration starts from a stiffer k_n and the stress is sampled more
    often, so that the short first calibration run at a large shear rate still has samples
    (a fixed ``every`` cannot serve 1e4 to 1e8 steps per point)."""
    every = p.stress_every_high if high_pe else p.stress_every
    return {
        "system": {"n": n or p.n, "phi": p.phi_pair[0], "kT": 1.0, "Pe": 1.0, "seed": p.seed},
        "potentials": [harmonic(p.kn_start_high if high_pe else p.kn_start)],
        "boundary": {"kind": "lees_edwards"},
        "integrator": {"kind": "euler_maruyama", "dt_fraction": 0.05},
        "observers": [{"kind": "stress", "every": every}, {"kind": "contacts", "every": 10 * every}],
        "run": {"equilibration_strain": p.equilibration_strain, "strain": p.strain, "chunk": p.chunk,
                **({"checkpoint_every": p.checkpoint_every} if p.checkpoint_every else {})},
        "stiffness": dict(p.stiffness),
    }


def sweep(name: str, base: dict, systems: dict, grid: dict, continuation: dict | None = None):
    """A validated SweepSpec (every point checked before anything runs)."""
    spec = {"name": name, "base": base, "systems": systems, "grid": grid}
    if continuation:
        spec["continuation"] = continuation
    return parse_sweep(spec)


def continuation(p: Params) -> dict | None:
    """The Pe scans' continuation: from the highest Pe down, each point starting from its
    neighbour's final state (None where the mode starts every point fresh)."""
    if p.continuation_strain is None:
        return None
    return {"axis": "system.Pe", "order": "descending", "equilibration_strain": p.continuation_strain}


def pe_scan(key: str, p: Params, systems, phis, pes=None, n: int | None = None, hard: bool = False,
            limit_base=None) -> dict:
    """A Pe scan as two sweeps, ``<key>_lowpe`` (Pe <= 1) and ``<key>_highpe`` (Pe > 1), which
    differ only in the calibration's starting k_n and the stress sampling interval (see
    sheared_base). ``systems``: label -> variant, or a function (p, high_pe) -> that dict.
    ``hard`` (a Brownian scan, in a mode with ``hard_dts``): the Pe <= 1 part is one hard-disk
    sweep per dt instead, ``<key>_lowpe_hd<i>`` (hard_disk_base). Read them back as one grid with
    :func:`figure_data.grid`, which takes the hard-disk points to dt -> 0. ``limit_base``: the base
    of the Pe <= 1 sweep instead of the soft one (the analogue at its rigid limit), its systems'
    variants then left out."""
    pes = list(p.pe if pes is None else pes)
    out = {}
    for part, high, values in (("lowpe", False, [v for v in pes if v <= 1]), ("highpe", True, [v for v in pes if v > 1])):
        if not values:
            continue
        sys_ = systems(p, high) if callable(systems) else systems
        hard_here = hard and not high and bool(p.hard_dts)
        bases = ({f"{key}_{HARD_PART}{i}": hard_disk_base(p, dt, n) for i, dt in enumerate(p.hard_dts)}
                 if hard_here else {f"{key}_{part}": sheared_base(p, n, high)})
        if limit_base is not None and not high:
            bases = {f"{key}_{part}": limit_base(p, n)}
            sys_ = {label: {} for label in sys_}
        for i, (name, base) in enumerate(bases.items()):
            if p.precision:  # each point stops at its target error (run.strain: the least production)
                base["precision"] = dict(p.precision)
            here = [v for v in values if v >= p.hard_ladder_min_pe] if hard_here and i > 0 else values
            if here:  # the finer dts' ladder: only from hard_ladder_min_pe up
                out[name] = sweep(name, base, sys_, {"system.phi": list(phis), "system.Pe": here}, continuation(p))
    return out


def _analogue_variant(eps_c):
    return lambda p, high: {"analogue": analogue(p, eps_c, p.kn_start_high if high else p.kn_start)}


# ----------------------------------------------------------------------------- shared sweeps
def brownian_pair(mode: str) -> dict:
    p = PARAMS[mode]
    return pe_scan("brownian_pair", p, {"brownian": brownian(p)}, p.phi_pair, hard=True)


def analogue_pair(mode: str) -> dict:
    p = PARAMS[mode]
    limit = (lambda p, n: analogue_limit_base(p, EPS_C_LONG, n)) if p.analogue_limit else None
    return pe_scan("analogue_pair", p, _analogue_variant(EPS_C_LONG), p.phi_pair, limit_base=limit)


def brownian_map(mode: str) -> dict:
    p = PARAMS[mode]
    return pe_scan("brownian_map", p, {"brownian": brownian(p)}, p.phi_map, hard=True)


def rigid_reference(mode: str) -> dict:
    p = PARAMS[mode]
    return {"rigid": sweep("rigid", sheared_base(p), {"rigid": rigid(p)},
                           {"system.phi": list(p.phi_rigid), "system.Pe": [p.rigid_pe]})}


PHI_PRESSURE_START = 0.80  # the packing the imposed-pressure runs start from (phi is their output)
RIGID_PRESSURE_DT_FRACTION = 0.2  # dt k_n/zeta of the imposed-pressure runs (see rigid_pressure)


def rigid_pressure(mode: str) -> dict:
    """The rigid reference between rough walls under an imposed normal stress P = 1 (kT = 1):
    J = eta_f gamma_dot / P is set by the shear rate (the Pe label: gamma_dot = Pe kT), phi is
    an output (``phi_measured``), and k_n = 1e4 P is known before the run (no calibration)."""
    p = PARAMS[mode]
    base = sheared_base(p)
    base["boundary"] = {"kind": "pressure_walls", "pressure": 1.0}
    # dt = 0.2 zeta/k_n: athermal harmonic disks are stable and correct there (docs/stability.md),
    # and under P it gives the mu and phi of 0.05 zeta/k_n within 1.1 sigma at J = 1e-2 ... 3e-4
    # (docs/validation.md, "The rigid limit at low J"), in a quarter of the steps
    base["integrator"] = {"kind": "euler_maruyama", "dt_fraction": RIGID_PRESSURE_DT_FRACTION}
    base["system"]["phi"] = PHI_PRESSURE_START
    base["observers"] = base["observers"] + [{"kind": "wall_gap", "every": p.stress_every},
                                             {"kind": "velocity_profile", "every": p.stress_every}]
    # the gap settles within a strain of order J zeta n Ly dLy / 8 (pressure_walls): at J = 0.01
    # about 0.6 at N = 100 and 4.5 at N = 1000, hence J <= 0.01 and the extra strain
    base["run"]["equilibration_strain"] = p.equilibration_strain + p.pressure_settle_strain
    return {"rigid_pressure": sweep("rigid_pressure", base, {"rigid_pressure": rigid(p)},
                                    {"system.phi": [PHI_PRESSURE_START], "system.Pe": list(p.j_pressure)})}


# The Green-Kubo runs (Pe = 0) have no strain clock, so the [stiffness] rule cannot calibrate them:
# k_n = 1e4 P0 from the zero-shear pressure P0 [kT/d^2] of N = 100 Brownian disks measured at
# these phi (20 time units after 20, at k_n = 1e4 P0 itself), interpolated log-linearly in phi
P_ZERO_SHEAR = {0.50: 1.66, 0.60: 3.4, 0.67: 5.8, 0.73: 9.4, 0.82: 45.0}
GK_EVERY = 5  # steps between the correlator's samples (a contact relaxes in ~10 at dt = 0.05 zeta/k_n)


def kn_zero_shear(phi: float) -> float:
    """k_n = 1e4 P0(phi) [kT/d^2], two significant digits (P_ZERO_SHEAR)."""
    xs = sorted(P_ZERO_SHEAR)
    p0 = math.exp(float(np.interp(phi, xs, [math.log(P_ZERO_SHEAR[x]) for x in xs])))
    return float(f"{1.0e4 * p0:.2g}")


def gk_key(phi: float) -> str:
    return f"brownian_gk_{round(phi * 100):d}"


def _gk_at(table: dict, default: float, phi: float, name: str) -> float:
    """table[phi], else default below the least tabulated phi; a phi above it that the table lacks
    is refused (a denser phi needs a longer run than the default)."""
    if phi in table:
        return float(table[phi])
    if table and phi > min(table):
        raise ValueError(f"{name} has no entry for phi = {phi}, above its least phi {min(table)}: "
                         f"add one (the Green-Kubo run lengths grow with the integral's cut-off)")
    return float(default)


def gk_time(p: Params, phi: float) -> float:
    """The Green-Kubo production at phi [eta_f d^3/kT]: gk_time_at's, else gk_time."""
    return _gk_at(p.gk_time_at, p.gk_time, phi, "gk_time_at")


def gk_equilibration(p: Params, phi: float) -> float:
    """The Green-Kubo equilibration at phi [eta_f d^3/kT]: gk_equilibration_at's, else gk_equilibration."""
    return _gk_at(p.gk_equilibration_at, p.gk_equilibration, phi, "gk_equilibration_at")


def gk_dt(p: Params, phi: float) -> float:
    """The Green-Kubo runs' time step at phi [eta_f d^3/kT]: gk_hard_dt for hard disks, else
    Euler-Maruyama's default dt_fraction 0.05 of zeta_eff/k_n, zeta_eff = 3 pi / (1 - phi) the drag
    at phi, k_n = kn_zero_shear(phi)."""
    if p.gk_hard_dt is not None:
        return p.gk_hard_dt
    return 0.05 * 3 * math.pi / ((1 - phi) * kn_zero_shear(phi))


def gk_replicas(p: Params, phi: float) -> int:
    """How many independent replicas the Green-Kubo point at phi runs (Params.gk_replica_particle_steps):
    the fewest r with n (equilibration + production / r) / dt within the bound."""
    if p.gk_replica_particle_steps is None:
        return 1
    per_time = p.n / gk_dt(p, phi)  # particle-steps per unit time
    equilibration = gk_equilibration(p, phi)
    if equilibration * per_time >= p.gk_replica_particle_steps:
        raise ValueError(f"gk_replica_particle_steps = {p.gk_replica_particle_steps:g} is below the "
                         f"equilibration alone at phi = {phi} ({equilibration * per_time:.3g})")
    r = 1
    while (equilibration + gk_time(p, phi) / r) * per_time > p.gk_replica_particle_steps:
        r += 1
    return r


def _gk_interactions(p: Params, phi: float, dt: float) -> dict:
    """The Green-Kubo scene's potentials, integrator and observers: hard disks under the bridge
    (gk_hard_dt; the stress sampled every hard_sample_time) or harmonic contacts at kn_zero_shear."""
    if p.gk_hard_dt is not None:  # hard_disk_base's hard core and stress, the bridge's collision step
        hard = hard_disk_base(p, dt)
        stress = next(o for o in hard["observers"] if o["kind"] == "stress")
        return {"potentials": hard["potentials"], "integrator": {**hard["integrator"], "kind": "heyes_melrose_bridge"},
                "observers": [{"kind": "stress_correlation", "every": 1}, stress]}
    return {"potentials": [harmonic(kn_zero_shear(phi))],
            "integrator": {"kind": "euler_maruyama", "dt_fraction": 0.05},
            "observers": [{"kind": "stress_correlation", "every": GK_EVERY}, {"kind": "stress", "every": p.stress_every}]}


def brownian_gk(mode: str) -> dict:
    """Green-Kubo eta_B at Pe = 0, one sweep per phi (its own run length in steps): Brownian disks
    in a Lees-Edwards box at rest, the stress_correlation observer (and the stress, for P0); hard
    disks under heyes_melrose_bridge where gk_hard_dt is set (full, smoke), else harmonic contacts
    at k_n = kn_zero_shear(phi) (quick). Sweep keys gk_key(phi). A point longer than
    gk_replica_particle_steps runs as gk_replicas independent seeds (a grid axis system.seed), each
    equilibrated in full (gk_equilibration(p, phi)) and running its share of gk_time(p, phi)."""
    p = PARAMS[mode]
    out = {}
    checkpoint = p.gk_checkpoint_every or p.checkpoint_every
    for phi in p.gk_phi:
        dt = gk_dt(p, phi)
        r = gk_replicas(p, phi)
        parts = _gk_interactions(p, phi, dt)
        base = {  # in this order (the sweep digest reads the scene as written)
            "system": {"n": p.n, "phi": phi, "kT": 1.0, "Pe": 0.0, "seed": p.seed},
            "potentials": parts["potentials"], "boundary": {"kind": "lees_edwards"},
            "integrator": parts["integrator"], "observers": parts["observers"],
            "run": {"equilibration_steps": int(math.ceil(gk_equilibration(p, phi) / dt)),
                    "steps": int(math.ceil(gk_time(p, phi) / r / dt)), "chunk": p.chunk,
                    # up to an hour and more a replica at N = 1000: checkpointed, the correlator with them
                    **({"checkpoint_every": checkpoint} if checkpoint else {})},
        }
        grid = {"system.phi": [phi], "system.Pe": [0.0]}
        if r > 1:
            grid["system.seed"] = [p.seed + i for i in range(r)]
        out[gk_key(phi)] = sweep(gk_key(phi), base, {"brownian": brownian(p)}, grid)
    return out


def mode_note(mode: str) -> str:
    return {"full": "full mode (the paper's parameters)",
            "quick": "quick mode (small N, short runs: shapes, not the paper's precision)",
            "smoke": "smoke mode (a software check: the numbers mean nothing)"}[mode]
