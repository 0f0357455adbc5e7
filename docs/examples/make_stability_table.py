"""Run the stability suite and the stability scans, and write docs/stability.md (and its picture).

    python docs/examples/make_stability_table.py            # short suite + scans (a few minutes)
    python docs/examples/make_stability_table.py --full     # the long forms too
    python docs/examples/make_stability_table.py --json results.jsonl   # also the raw results

Everything in the page comes from the runs made by this script on the machine it runs on; the
date, machine and versions are written at the top of the page.
"""
from __future__ import annotations

import argparse
import importlib
import datetime
import json
import math
import os
import platform
import sys
import time
from pathlib import Path


import rheosim
from rheosim import validation as stab
from rheosim.runtime.simulation import Simulation

# the scans' case runners: the module (rheosim.validation.cases is also the name of a function)
stab_cases = importlib.import_module("rheosim.validation.cases")

DOCS = Path(__file__).resolve().parents[1]
SCAN_STRAIN = 40.0  # the dt scans run longer than the suite's cases: they resolve smaller biases


# ----------------------------------------------------------------------------- scans

def dt_scan(cs, noise, strain=SCAN_STRAIN):
    """Dense sheared harmonic disks (phi 0.8, Pe 1, k_n 1e4, N 100) at dt = c zeta/k_n against the
    dt = 0.0125 zeta/k_n reference: outcome and the ratios P/P_ref, z/z_ref."""
    rows = []
    for c in cs:
        case = stab.Case(f"scan_{c}", "dt", "", stab.STABLE, stab_cases._dt_explicit,
                         {"c": c, "noise": noise, "strain": strain}, cause="too large",
                         remedy=r"largest stable dt|" + stab_cases._EXPLICIT_DT)
        r = case()
        ck = r.checks
        rows.append({"c": c, "outcome": r.outcome, "message": r.message,
                     "P": ck.get("P"), "P_err": ck.get("P_err"), "P_ref": ck.get("P_ref"),
                     "P_ref_err": ck.get("P_ref_err"), "z": ck.get("z"), "z_err": ck.get("z_err"),
                     "z_ref": ck.get("z_ref"), "z_ref_err": ck.get("z_ref_err"),
                     "worst": ck.get("worst_dev_sigma"), "wall_s": r.wall_s, "steps": r.steps})
    return rows


def sheared_bisection(noise, lo, hi, tol=0.02):
    """Largest c with a stable-and-correct verdict, by bisection between lo (passes) and hi (fails)."""
    def ok(c):
        case = stab.Case("b", "dt", "", stab.STABLE, stab_cases._dt_explicit,
                         {"c": round(c, 4), "noise": noise, "strain": SCAN_STRAIN}, cause="x", remedy="x")
        return case().outcome in (stab.STABLE, stab.UNRESOLVED)  # stable: no stop, not shown wrong
    return stab.bisect(ok, lo, hi, tol=tol)


def min_gap_run(eps_c, c_dt, strain=0.2, every=100):
    """Smallest gap seen (every ``every`` steps) in the entropic_log analogue run at dt = c_dt zeta eps^2."""
    state = stab.relaxed_entropic_state(64, 0.8, eps_c)
    dt = c_dt * 3 * math.pi / (1 - state.phi) * eps_c ** 2
    spec = stab.scene([{"kind": "entropic_log", "eps_c": eps_c}], n=64, phi=0.8, Pe=0.1, noise=False,
                      integrator={"kind": "euler_maruyama", "dt": dt}, contacts=False, every=1000)
    sim = Simulation(spec, state=state)
    sim.run(strain=0.1, record=False)
    hmin = math.inf
    left = sim.steps_for_strain(strain)
    while left > 0:
        k = min(every, left)
        sim.run(steps=k, record=False)
        left -= k
        hmin = min(hmin, float(stab.pair_gaps(sim.state).min()))
    return hmin, sim.zeta


def log_threshold(eps_c, lo, hi, strain=0.2, steps=6):
    """Largest c_dt (dt = c_dt zeta eps_c^2/kT) with a stable-and-correct verdict: bisection in log c."""
    def ok(c):
        case = stab.Case("b", "eps_c", "", stab.STABLE, stab_cases._epsc,
                         {"kind": "entropic_log", "eps_c": eps_c, "c_dt": c, "strain": strain},
                         cause="x", remedy="x")
        r = case()
        return r.outcome in (stab.STABLE, stab.UNRESOLVED), r
    good, r_lo = ok(lo)
    if not good:
        return {"eps_c": eps_c, "error": f"c = {lo} already fails: {r_lo.message}"}
    bad, r_hi = ok(hi)
    if bad:
        return {"eps_c": eps_c, "error": f"c = {hi} still passes"}
    first_fail = r_hi.message
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        passed, r = ok(mid)
        if passed:
            lo = mid
        else:
            hi, first_fail = mid, r.message
    hmin, zeta = min_gap_run(eps_c, lo / 4, strain)
    dt_lo = lo * zeta * eps_c ** 2
    return {"eps_c": eps_c, "c_pass": lo, "c_fail": hi, "dt_pass": dt_lo, "dt_fail": hi * zeta * eps_c ** 2,
            "h_min": hmin, "dt_over_zeta_hmin2": dt_lo / (zeta * hmin ** 2), "fail_message": first_fail}


def adaptive_check():
    """entropic_log analogue (phi 0.8, Pe 0.1, N 64, strain 0.2 after 0.1) with each integrator: mean P and
    tau, and the mean accepted sub-step of adaptive_heun. eps_c 0.005 holds pairs at the cut-off."""
    from rheosim.core.statistics import mean_with_error

    rows = []
    for eps, runs in (
            (0.005, [("euler_maruyama", 0.05, {}), ("euler_maruyama", 0.0125, {}), ("heun", 0.025, {}),
                     ("heun", 0.0125, {}), ("adaptive_heun", 1.0, {}), ("adaptive_heun", 1.0, {"tolerance": 1e-5}),
                     ("adaptive_heun", 0.1, {})]),
            (0.1, [("euler_maruyama", 1e-4, {}), ("adaptive_heun", 0.05, {}),
                   ("adaptive_heun", 0.05, {"tolerance": 1e-5})])):
        state = stab.relaxed_entropic_state(64, 0.8, eps)
        zeta = 3 * math.pi / (1 - state.phi)
        for kind, c, extra in runs:
            dt = c * zeta * eps ** 2
            n_steps = int(round(0.2 / 0.1 / dt))
            spec = stab.scene([{"kind": "entropic_log", "eps_c": eps}], n=64, phi=0.8, Pe=0.1, noise=False,
                              integrator={"kind": kind, "dt": dt, **extra}, contacts=False,
                              every=max(1, n_steps // 4000))
            sim = Simulation(spec, state=state)
            t0 = time.perf_counter()
            sim.run(strain=0.1, record=False)
            sim.run(strain=0.2)
            wall = time.perf_counter() - t0
            v = sim.samples["stress"].values
            P, tau = mean_with_error(v[:, 2]), mean_with_error(-v[:, 1])
            stats = sim.integrator_stats
            rows.append({"eps_c": eps, "integrator": kind, "c": c, "dt": dt, "extra": extra, "P": P.mean,
                         "P_err": P.stderr, "tau": tau.mean, "tau_err": tau.stderr, "wall_s": wall,
                         "mean_substep": stats.get("mean_dt"), "rejected": stats.get("rejected")})
    return rows


# ----------------------------------------------------------------------------- page

def _fmt_cost(r):
    if not r.steps:
        return f"{r.wall_s:.2f} s, 0 steps"
    return f"{r.wall_s:.2f} s, {r.steps:,} steps, {r.ns_per_particle_step:.0f} ns"


def _evidence(r):
    ck = r.checks
    if "worst_dev_sigma" in ck:
        parts = [f"P {ck['P']:.4g}±{ck['P_err']:.2g} vs {ck['P_ref']:.4g}±{ck['P_ref_err']:.2g}"]
        if "z" in ck:
            parts.append(f"z {ck['z']:.3g} vs {ck['z_ref']:.3g}")
        parts.append(f"worst {ck['worst_dev_sigma']:.1f}σ")
        if "kn_over_P" in ck:
            parts.append(f"k_n/P {ck['kn_over_P']:.3g}")
        return "; ".join(parts)
    if "rel_dev" in ck:
        return f"gap {ck['measured']:.4g} vs exact {ck['exact']:.4g}"
    if "max_dr" in ck:
        return f"max Δr {ck['max_dr']:.2g} d (tol {ck['tol']:g}) vs dt/4; moved {ck['max_moved']:.2g} d"
    if "error" in ck:
        bits = [ck["error"]]
        if "stop_step" in ck:
            bits.append(f"step {ck['stop_step']}, kept {ck['kept_step']}")
        if not ck.get("cause_named", True):
            bits.append("cause not named")
        if not ck.get("remedy_named", True):
            bits.append("remedy not named")
        return ", ".join(bits)
    return ""


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def plot(scan_a, scan_b, dense, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.8), sharex=True)
    for ax, key, label in ((axes[0], "z", "z / z_ref"), (axes[1], "P", "P / P_ref")):
        for rows, name, mk in ((scan_a, "athermal", "o"), (scan_b, "Brownian", "s")):
            xs, ys, es = [], [], []
            for row in rows:
                if row[key] is None:
                    continue
                xs.append(row["c"])
                ys.append(row[key] / row[key + "_ref"])
                es.append(math.hypot(row[key + "_err"] / row[key + "_ref"],
                                     row[key] * row[key + "_ref_err"] / row[key + "_ref"] ** 2))
            ax.errorbar(xs, ys, es, marker=mk, ls="-", capsize=2, label=name)
            stopped = [row["c"] for row in rows if row[key] is None]
            for c in stopped:
                ax.axvline(c, color="0.6", ls=":", lw=1)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axvline(dense[1], color="C3", ls="--", lw=1, label=f"dense limit 2k/λmax = {dense[1]:.2f}")
        ax.axvline(0.5, color="C2", ls="--", lw=1, label="pair overshoot 0.5")
        ax.axvline(1.0, color="C4", ls="-.", lw=1, label="refused above 1")
        ax.set_xlabel("dt k_n / ζ")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Dense sheared harmonic disks (φ 0.8, Pe 1, N 100): dt against a dt = 0.0125 ζ/k_n reference",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def machine():
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba

    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numba {numba.__version__}, "
            f"rheosim {rheosim.__version__}, NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="include the long (slow) cases")
    ap.add_argument("--json", type=Path, help="also write the raw results as JSON lines")
    ap.add_argument("--out", type=Path, default=DOCS / "stability.md")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    date = datetime.date.today().isoformat()

    def tick(r):
        print(f"{r.name:45s} {r.outcome:20s} {r.wall_s:7.2f} s  {r.message[:90]}", file=sys.stderr)

    results = stab.run_stability_suite(quick=not args.full, progress=tick)
    pair = stab.pair_overshoot_limit(False)
    wall = stab.pair_overshoot_limit(True)
    dense = stab.dense_stability_limit()
    print(f"pair {pair} wall {wall} dense {dense}", file=sys.stderr)
    cs = [0.05, 0.1, 0.2, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9, 1.0]
    scan_a = dt_scan(cs, noise=False)
    scan_b = dt_scan(cs, noise=True)
    first_bad = {}
    for name, rows in (("athermal", scan_a), ("brownian", scan_b)):
        ok = (stab.STABLE, stab.UNRESOLVED)
        good = [r["c"] for r in rows if r["outcome"] in ok]
        bad = [r["c"] for r in rows if r["outcome"] not in ok and r["c"] > (good[0] if good else 0)]
        last_good = max((c for c in good if not bad or c < min(bad)), default=None)
        first_bad[name] = (last_good, min(bad) if bad else None)
    bis = {name: sheared_bisection(name == "brownian", lo, hi) if lo is not None and hi is not None else None
           for name, (lo, hi) in first_bad.items()}
    print(f"scan brackets {first_bad} bisection {bis}", file=sys.stderr)
    logs = [log_threshold(0.1, 1e-4, 1e-2), log_threshold(0.02, 3e-3, 0.3), log_threshold(0.005, 0.01, 1.0)]
    print(f"log thresholds {logs}", file=sys.stderr)
    adaptive = adaptive_check()
    print(f"adaptive check {adaptive}", file=sys.stderr)
    img = DOCS / "img" / "stability_dt_scan.png"
    plot(scan_a, scan_b, dense, img)
    total = time.perf_counter() - t0
    if args.json:
        with args.json.open("w") as f:
            for r in results:
                f.write(json.dumps(r.as_dict()) + "\n")
            f.write(json.dumps({"pair": pair, "wall": wall, "dense": dense, "scan_athermal": scan_a,
                                "scan_brownian": scan_b, "bisection": bis, "log": logs, "adaptive": adaptive}) + "\n")
    page = render(results, pair, wall, dense, scan_a, scan_b, first_bad, bis, logs, adaptive, date, total,
                  args.full)
    args.out.write_text(page)
    print(f"wrote {args.out} and {img} in {total:.0f} s", file=sys.stderr)


def render(results, pair, wall, dense, scan_a, scan_b, first_bad, bis, logs, adaptive, date, total, full):
    counts = {o: sum(r.outcome == o for r in results) for o in stab.OUTCOMES}
    as_expected = sum(r.outcome == r.expected for r in results)
    wrong = [r for r in results if r.outcome == stab.WRONG]
    unclear = [r for r in results if r.outcome == stab.UNCLEAR]
    L = []
    add = L.append
    add("<!-- Generated by docs/examples/make_stability_table.py from real runs; do not edit by hand. -->")
    add("")
    add("# Stability: stiff and extreme scenes")
    add("")
    add(f"Measured on {date} on {machine()}; the {'full' if full else 'short'} suite plus the scans below "
        f"took {total:.0f} s. Regenerate with `python docs/examples/make_stability_table.py` (`--full` adds the "
        "long cases). The same cases run as `tests/test_stability.py` (short form; `RHEOSIM_FULL=1` for the long "
        "ones) and from Python as `rheosim.validation.run_stability_suite(quick=True)`.")
    add("")
    add("Each case is small (N = 2 … 100, at most a few 10⁵ steps) and ends in one of five outcomes:")
    add("")
    add("* **stable-and-correct** — it ran, and agrees with a reference: the same scene at dt/4, or "
        "Euler–Maruyama at a small dt for the explicit-dt and adaptive cases (the mean P, τ and, for harmonic "
        "contacts, the coordination number z within 3 *paired* standard errors: the error of the difference "
        "of the two runs, which share their start; block averaging, see the user guide) while resolving a 5 % "
        "difference, the same deterministic trajectory at dt/4 to 10⁻³ d, or the exact solution to 5 %;")
    add("* **stable-unresolved** — it ran to the end without complaint and is not shown wrong, but its "
        "comparison cannot resolve a 5 % difference at 3 paired standard errors: stable, correctness not "
        "shown (the short form is too short for that);")
    add("* **clear-stop** — a `SpecError` before anything ran (the packing's refusal included), or a "
        "`SimulationError` keeping a good last state, whose message names the cause and a remedy (each case "
        "lists the words it looks for in `rheosim.validation.cases()`);")
    add("* **silent-wrong** — it ran to the end without complaint but disagrees with the reference;")
    add("* **unclear-stop** — it stopped, but the message misses the cause or the remedy.")
    add("")
    add(f"Of {len(results)} cases, {as_expected} ended as expected; outcomes: "
        + ", ".join(f"{n} {o}" for o, n in counts.items()) + ". Short runs give wide error bars (many "
        "estimates are flagged `unconverged` by the blocking analysis, so they are lower bounds); a "
        "statistical verdict is `stable-and-correct` only where it resolves a 5 % difference, else "
        "`stable-unresolved`. Before 2026-12-23 the verdicts used independent errors, which hide biases "
        "many times smaller than themselves in runs from one start, and no resolution was required: "
        "then 200.9 ± 40 against 179.9 ± 21 passed.")
    add("")
    add("By group (outcome of each case, in table order; `*` marks a case that did not end as expected):")
    add("")
    groups = {}
    for r in results:
        groups.setdefault(r.group, []).append(r)
    short = {stab.STABLE: "ok", stab.STOP: "stop", stab.WRONG: "WRONG", stab.UNCLEAR: "unclear",
             stab.UNRESOLVED: "unresolved"}
    for g, rs in groups.items():
        add(f"* **{g}**: " + ", ".join(f"`{r.name}` {short[r.outcome]}{'' if r.outcome == r.expected else '*'}"
                                       for r in rs))
    kp = [r.checks["kn_over_P"] for r in results if r.group == "stiffness" and "kn_over_P" in r.checks]
    if kp:
        add(f"* measured k_n/P over the stiffness cases: {min(kp):.3g} to {max(kp):.3g}.")
    add("")
    add("Cost: wall seconds, steps and ns per particle-step of the case run itself (the loop already compiled; "
        "the reference run is not counted; for `adaptive_heun` a step is a macro step, however many sub-steps "
        "it took).")
    add("")
    add("| case | parameters | expected | outcome | message (first line) | evidence | cost |")
    add("|---|---|---|---|---|---|---|")
    for r in results:
        out = f"**{r.outcome}**" if r.outcome != r.expected else r.outcome
        add(f"| `{r.name}` | {_cell(r.params)} | {r.expected} | {out} | {_cell(r.message[:240])} | "
            f"{_cell(_evidence(r))} | {_fmt_cost(r)} |")
    add("")
    add("## The time step against the contact stiffness")
    add("")
    add(f"* **One pair.** One Euler step multiplies the overlap of two mobile disks by 1 − 2 dt k_n/ζ. "
        f"Bisection on \"the overlap does not change sign in one step\" gives dt k_n/ζ = {pair[0]:.3f} "
        f"(theory {pair[1]}); against a fixed (wall) disk the factor is 1 − dt k_n/ζ and the bisection "
        f"reaches {wall[0]:.3f} (theory {wall[1]}, where the framework's refusal starts). The textbook limit "
        "2 is the linear *stability* limit of a spring tied to a fixed point; for two mobile disks it is 1. "
        "A one-sided contact never diverges alone: past these limits the overshoot opens the contact.")
    add(f"* **A caged, compressed packing** (φ = 0.87, N = 64, all contacts closed): a 10⁻⁹ d perturbation "
        f"grows above dt k_n/ζ = {dense[0]:.3f} (bisection, 400 steps), and the Hessian of the packing gives "
        f"2 k_n/λ_max = {dense[1]:.3f}. The framework integrates exactly what the linear theory says, and "
        "the limit of a dense packing is far below both the pair limit and the refusal threshold.")
    add(f"* **Dense sheared suspensions** (φ 0.8, Pe 1, k_n = 10⁴, N 100, strain {SCAN_STRAIN:g} after 0.5) "
        "against the dt = 0.0125 ζ/k_n reference (ratios ± one standard error; \"worst\" is the largest "
        "deviation of P, τ, z in combined standard errors):")
    add("")
    add("| dt k_n/ζ | athermal outcome | z / z_ref | P / P_ref | worst | Brownian outcome | z / z_ref | P / P_ref | worst |")
    add("|---|---|---|---|---|---|---|---|---|")

    def ratio(r, k):
        if r[k] is None:
            return "—"
        q = r[k] / r[k + "_ref"]
        e = q * math.hypot(r[k + "_err"] / r[k], r[k + "_ref_err"] / r[k + "_ref"])
        return f"{q:.3f} ± {e:.3f}"

    def worst(r):
        return "—" if r["worst"] is None else f"{r['worst']:.1f}σ"

    for ra, rb in zip(scan_a, scan_b):
        add(f"| {ra['c']:g} | {ra['outcome']} | {ratio(ra, 'z')} | {ratio(ra, 'P')} | {worst(ra)} | "
            f"{rb['outcome']} | {ratio(rb, 'z')} | {ratio(rb, 'P')} | {worst(rb)} |")
    add("")
    for name, (lo, hi) in first_bad.items():
        b = bis.get(name)
        if lo is None:
            add(f"* {name}: no dt passed.")
        elif hi is None:
            add(f"* {name}: every dt up to the refusal passed.")
        else:
            add(f"* {name}: the last passing grid point is {lo:g}, the first failing {hi:g}; bisection between "
                f"them (same criterion, so statistical) puts the limit at dt k_n/ζ ≈ {b:.2f}.")
    add("")
    add("![z and P against dt](img/stability_dt_scan.png)")
    add("")
    add("## What dt the entropic potentials need near contact")
    add("")
    add("`generalized_entropic` is finite at contact: its steepest slope is kT/s₀² = 2k_n/π < k_n, so the "
        "default dt = 0.05 ζ/k_n serves it, and the cases above agree with dt/4 for ε_c from 0.1 down to "
        "0.005 d. The pure `entropic_log` force kT/h has no bounded stiffness; its dt must resolve the smallest "
        "gap h_min the run reaches (slope kT/h²). Bisection in dt for the dense analogue (φ 0.8, Pe 0.1, "
        "N 64, strain 0.2, each dt judged against dt/4), with h_min the smallest gap seen in a run at a quarter "
        "of the largest passing dt:")
    add("")
    add("| ε_c [d] | largest passing dt | first failing dt | in ζ ε_c²/kT | h_min [d] | dt / (ζ h_min²/kT) | how the first failing dt ends |")
    add("|---|---|---|---|---|---|---|")
    for g in logs:
        if "error" in g:
            add(f"| {g['eps_c']:g} | — | — | — | — | — | {_cell(g['error'])} |")
            continue
        add(f"| {g['eps_c']:g} | {g['dt_pass']:.3g} | {g['dt_fail']:.3g} | {g['c_pass']:.3g} | {g['h_min']:.3g} | "
            f"{g['dt_over_zeta_hmin2']:.3g} | {_cell(g['fail_message'][:160])} |")
    add("")
    add("The passing dt is set by the gaps the dynamics reaches (dt ≈ 0.2–0.7 ζ h_min²/kT here), not by ε_c "
        "(it is not monotone in ε_c), and it is a property of one short run: a longer run meets smaller gaps "
        "(`entropic_log_eps_0.005_c0.05_long` stops at a strain near 1 with a dt that passes over 0.2). A fixed "
        "rule such as dt = c ζ ε_c²/kT is no guarantee; what keeps the pure form honest is the step control of "
        "SPEC 1. The gap check (`run.max_gap_closure` f, on by default at 0.5 for potentials unbounded at "
        "contact) stops a step that changes the gap g of a pair in range by more than the fraction f, "
        "either way and symmetric in log g: it closes to below (1 − f) g, or it opens beyond g/(1 − f). "
        "A pair thrown open past ε_c in one step is caught too (`entropic_log_pair_gap_1e-05`: one Euler "
        "step would take the gap from 10⁻⁵ to 0.42 d). The message names the pair, the two gaps and the "
        "dt that keeps that step within f: for a drift the change is linear in dt, so one step at 0.9 of "
        "that dt passes and one at 1.1 times it stops (`tests/test_gap_check.py`). A start with overlaps "
        "is refused before it runs.")
    add("")
    add("### The integrators on the pure 1/h force")
    add("")
    add("The same analogue scene (φ 0.8, Pe 0.1, N 64, strain 0.2 after 0.1, the same start) with each "
        "integrator; dt is given in ζ ε_c²/kT (the macro step for `adaptive_heun`, whose default tolerance is "
        "10⁻³ d). With ε_c = 0.005 d the force at the cut-off, kT/ε_c = 200 kT/d, exceeds the typical contact "
        "force, so most interacting pairs sit at h ≈ ε_c, where the force jumps from kT/ε_c to 0; with "
        "ε_c = 0.1 d they sit inside the range.")
    add("")
    add("| ε_c | integrator | dt [ζ ε_c²/kT] | options | P | τ | mean accepted sub-step | rejected | wall s |")
    add("|---|---|---|---|---|---|---|---|---|")
    for row in adaptive:
        sub = "—" if row["mean_substep"] is None else f"{row['mean_substep']:.3g}"
        rej = "—" if row["rejected"] is None else f"{row['rejected']:,}"
        opts = ", ".join(f"{k} {v:g}" for k, v in row["extra"].items()) or "defaults"
        add(f"| {row['eps_c']:g} | {row['integrator']} | {row['c']:g} | {opts} | {row['P']:.3g} ± {row['P_err']:.2g} "
            f"| {row['tau']:.3g} ± {row['tau_err']:.2g} | {sub} | {rej} | {row['wall_s']:.1f} |")
    add("")
    add("All runs start from the same state and are deterministic, so their differences are far more "
        "significant than the error bars (which measure the fluctuation of one run in time) suggest. "
        "Each run's P against Euler–Maruyama at its smallest dt, same ε_c:")
    add("")
    for eps in sorted({row["eps_c"] for row in adaptive}, reverse=True):
        rows = [row for row in adaptive if row["eps_c"] == eps]
        ref = min((row for row in rows if row["integrator"] == "euler_maruyama"), key=lambda row: row["c"])
        devs = ", ".join(f"{row['integrator']} {row['c']:g}"
                         + (" (" + ", ".join(f"{k} {v:g}" for k, v in row["extra"].items()) + ")" if row["extra"] else "")
                         + f": {100 * (row['P'] / ref['P'] - 1):+.1f} %" for row in rows if row is not ref)
        add(f"* ε_c = {eps:g}: {devs}.")
    add("")
    add("A two-stage step moves the disks by the *average* of the forces at its start and at its predictor. "
        "With a force discontinuous at ε_c, a pair pushed against the cut-off slides along it: in one step "
        "the force is on, in the next it is off. The start-of-step force alone is then not the force "
        "that moved the pair. Under `adaptive_heun`, whose sub-steps are short where the force is on, "
        "it gave about half the pressure, and a value that moved with the macro step (measured before "
        "the change: 8.8, and 7.9 at tolerance 10⁻⁵, against 15.9 for Euler–Maruyama; fixed-step Heun gave "
        "14.1). The stress observer therefore samples the "
        "force the step applies (`Observer.time_average`). Under `heun` that is the average of the two "
        "evaluations. Under `adaptive_heun` it is that average taken over the sub-steps of the macro "
        "step, weighted by their lengths. With one force evaluation per step nothing changes. "
        "`tests/test_adaptive.py` checks this sample against the exact time average for a pair that "
        "the 1/h force pushes open, and `tests/test_integrators.py` checks it against the Heun average "
        "of a contact pair and against the Ornstein–Uhlenbeck stationary variance of the scheme.")
    add("")
    add("## Findings")
    add("")
    if wrong:
        add("Silent wrong answers (no stop, disagreement with the reference):")
        add("")
        for r in wrong:
            add(f"* `{r.name}` ({r.params}): {r.message}. {_evidence(r)}.")
        add("")
    if unclear:
        add("Stops whose message misses the cause or the remedy:")
        add("")
        for r in unclear:
            add(f"* `{r.name}`: \"{r.message[:200]}\" ({_evidence(r)}).")
        add("")
    gaps = sorted({r.known_gap for r in results if r.known_gap})
    if not (wrong or unclear or gaps):
        add("Every case ended as expected: no silent wrong answer, no stop whose message misses its cause "
            "or remedy, and no case marked as a known gap.")
        add("")
    if gaps:
        add("Changes these cases ask for (the tests are marked xfail with these reasons until they are made):")
        add("")
        for g in gaps:
            add(f"* {g}.")
        add("")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    main()
