"""Where the single-core loop's time goes, at N = 1000 (the bench_core scene).

    python benchmarks/profile_core.py [--n 1000] [--reps 5] [--seconds 1.0] [--near-list auto|on|off]

For each case (Brownian, athermal), in one process and from one warmed-up state: the framework
loop (``Simulation.run``, whole chunks, observers recording) and the hand-written kernel
(``hand_fused.run_hand``), interleaved, ``--reps`` segments each (medians); then each part of a
step timed alone (``call_*``, ns per disk and call), in a compiled loop that calls the loop
module's own kernels, cycling over 16 states 3 steps apart (so that the branch predictors
cannot learn one state), the list built at the first:

* ``forces_fast``: the Verlet-list pass of a non-sampling step; ``forces``: that of a sampling
  step; ``forces_near`` / ``near_refresh``: the near list's pass and its refresh (where the loop
  has one, rheosim.compose.near); ``noise``: the step's batch of kicks (Brownian); ``build``: one
  rebuild of the Verlet list (``build_pairs`` + ``pair_owners``).

For a loop without the near list, ``part_*`` splits the step's time: those calls times how
often a step makes them, and ``move_and_rest`` (the update, the list's displacement record,
the wrap, the rebuild test) the remainder. ``chunk_call_overhead_us``: the Python around one
``run_chunk`` call (``run(steps=1)`` minus one step). Then the machine: a copy kernel (bytes/ns,
L1-resident), sqrt + divide per element (scalar and vectorized), and one normal pair of
``rheosim.core.rng.normal_pairs`` (Threefry-2x64-13 + ziggurat, drawn as a batch of 1000). The
one-minute load average comes with each line: on a shared machine only the ratios measured in
the same process mean much.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from rheosim.geometry.neighbours import build_pairs, pair_owners  # noqa: E402
from rheosim.core.rng import normal_pairs  # noqa: E402
from rheosim.runtime.simulation import Simulation, initial_state  # noqa: E402
from rheosim.scene.specs import parse_scene  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_core import Hand, scene  # noqa: E402


@njit
def _rep_fast(f, reps, states, diam, owner, nbr, npairs, sel, scratch, force, Lx, Ly, off, reach, p0):
    s = 0.0
    for r in range(reps):
        s += f(states[r % states.shape[0]], diam, owner, nbr, npairs, sel, scratch, force, Lx, Ly, off, reach, p0)
    return s


@njit
def _rep_near(f, reps, states, ni, nj, ndij, nrc2, nkeep, m, rowx, rowy, bx, by, br, bf, force, Lx, Ly, off, p0):
    s = 0.0
    for r in range(reps):
        s += f(states[r % states.shape[0]], ni, nj, ndij, nrc2, nkeep, m, rowx, rowy, bx, by, br, bf, force, Lx, Ly,
               off, p0)
    return s


@njit
def _rep_refresh(f, reps, states, diam, owner, nbr, npairs, Lx, Ly, off, reach, s2, delta, dnear, ni, nj, ndij, nrc2,
                 nkeep, rowx, rowy):
    m = 0
    for r in range(reps):
        m += f(states[r % states.shape[0]], diam, owner, nbr, npairs, Lx, Ly, off, reach, s2, delta, dnear, ni, nj,
               ndij, nrc2, nkeep, rowx, rowy)[0]
    return m


@njit
def _rep_full(f, reps, states, diam, start, nbr, force, Lx, Ly, off, band_half, reach, p0):
    s = 0.0
    for r in range(reps):
        s += f(states[r % states.shape[0]], diam, start, nbr, force, Lx, Ly, off, band_half, reach, p0, True)[1]
    return s


@njit
def _rep_noise(f, reps, key, amp, sz, out):
    for r in range(reps):
        f(key, r, amp, sz, out)
    return out[0, 0]


@njit
def _rep_build(reps, states, diam, Lx, Ly, off, extra, start, nbr, owner):
    c = 0
    for r in range(reps):
        c += build_pairs(states[r % states.shape[0]], diam, Lx, Ly, off, True, extra, start, nbr)
        pair_owners(start, diam.shape[0], owner)
    return c


@njit
def _rep_normals(reps, out):
    for r in range(reps):
        normal_pairs(np.uint64(12345), r, 0, out)
    return out[0, 0]


@njit
def _copy_kernel(reps, a, b):
    for _ in range(reps):
        for k in range(a.size):
            b[k] = a[k]
    return b[0]


@njit(error_model="numpy")
def _sqrt_div_vec(reps, a, b, out):
    for _ in range(reps):
        for k in range(a.size):
            out[k] = b[k] / math.sqrt(a[k])
    return out[0]


@njit(error_model="numpy")
def _sqrt_div_scalar(reps, a, b, out):
    # a running sum through the loop keeps it scalar (no fastmath: no reassociation, no vectors)
    s = 0.0
    for _ in range(reps):
        for k in range(a.size):
            s += b[k] / math.sqrt(a[k])
    out[0] = s
    return s


def _time(fn, *args, min_s=0.2):
    """Seconds per call of fn(reps, *args) (reps grown until a call takes min_s), best of 3."""
    reps = 1
    fn(reps, *args)
    while True:
        t = time.perf_counter()
        fn(reps, *args)
        dt = time.perf_counter() - t
        if dt >= min_s:
            break
        reps *= 2 if dt < min_s / 4 else 1
        reps = max(reps, int(reps * min_s / max(dt, 1e-9)) + 1) if dt >= min_s / 4 else reps
    best = dt
    for _ in range(2):
        t = time.perf_counter()
        fn(reps, *args)
        best = min(best, time.perf_counter() - t)
    return best / reps


def floor_numbers() -> dict:
    """The machine: copy bandwidth (L1-resident, 16 KiB), and sqrt + divide per element."""
    a = np.random.default_rng(0).uniform(1.0, 2.0, 2048)
    b = np.empty_like(a)
    out = np.empty_like(a)
    t_copy = _time(_copy_kernel, a, b)
    t_vec = _time(_sqrt_div_vec, a, a, out)
    t_sca = _time(_sqrt_div_scalar, a, a, out)
    pairs = np.empty((1000, 2))
    t_rng = _time(lambda k: _rep_normals(k, pairs))
    return {"copy_bytes_per_ns": round(2 * 8 * a.size / (t_copy * 1e9), 1),
            "normal_pairs_ns_per_pair": round(t_rng / 1000 * 1e9, 3),
            "sqrt_div_vector_ns": round(t_vec / a.size * 1e9, 3),
            "sqrt_div_scalar_ns": round(t_sca / a.size * 1e9, 3)}


def parts(sim: Simulation, states: np.ndarray) -> dict:
    """ns per call of each part of a step, cycling over ``states`` (positions a few steps apart, so
    that the branch predictors cannot learn one state), the list built at the first."""
    mod = sim.composition.module
    st = sim.state
    pos, diam = states[0], st.diameters
    n = diam.size
    Lx, Ly, off = st.Lx, st.Ly, float(sim.loop_box[2])
    start = np.zeros(n + 1, dtype=np.int64)
    nbr = np.zeros(sim._nbr.size * 2, dtype=np.int64)
    owner = np.empty(nbr.size, dtype=np.int64)
    extra = sim.reach + sim.spec.run.skin
    npairs = build_pairs(pos, diam, Lx, Ly, off, True, extra, start, nbr)
    pair_owners(start, n, owner)
    sel = np.empty(nbr.size, dtype=np.int64)
    scratch = np.empty((nbr.size, 4))
    force = np.zeros((n, 2))
    p0 = sim.potential_params[0]
    out = {"pairs_listed_per_disk": round(npairs / n, 3)}
    out["forces_fast"] = _time(lambda k: _rep_fast(mod.forces_fast, k, states, diam, owner, nbr, npairs, sel,
                                                     scratch, force, Lx, Ly, off, sim.reach, p0))
    out["forces"] = _time(lambda k: _rep_full(mod.forces, k, states, diam, start, nbr, force, Lx, Ly, off,
                                              float(sim.loop_box[4]), sim.reach, p0))
    out["build"] = _time(lambda k: _rep_build(k, states, diam, Lx, Ly, off, extra, start, nbr, owner))
    if hasattr(mod, "forces_near"):
        cap = nbr.size
        ni, nj = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
        ndij, nrc2, nkeep = np.empty(cap), np.empty(cap), np.empty(cap)
        rowx, rowy, delta, dnear = np.zeros(n), np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2))
        s2 = mod.NEAR_FRACTION * sim.spec.run.skin
        m, _ = mod.near_refresh(pos, diam, owner, nbr, npairs, Lx, Ly, off, sim.reach, s2, delta, dnear, ni, nj, ndij,
                                nrc2, nkeep, rowx, rowy)
        out["pairs_near_per_disk"] = round(m / n, 3)
        bufs = [np.empty(cap) for _ in range(4)]
        out["forces_near"] = _time(lambda k: _rep_near(mod.forces_near, k, states, ni, nj, ndij, nrc2, nkeep, m, rowx,
                                                       rowy, *bufs, force, Lx, Ly, off, p0))
        out["near_refresh"] = _time(lambda k: _rep_refresh(mod.near_refresh, k, states, diam, owner, nbr, npairs, Lx,
                                                           Ly, off, sim.reach, s2, delta, dnear, ni, nj, ndij, nrc2,
                                                           nkeep, rowx, rowy))
    if sim.spec.noise is not None:
        kicks = np.empty((n, 2))
        out["noise"] = _time(lambda k: _rep_noise(mod.noise_batch_kernel, k, sim.noise_key, sim.noise_amp,
                                                  sim._sz, kicks))
    # pairs in range (the fast pass's second loop)
    d = pos[nbr[:npairs]] - pos[owner[:npairs]]
    out["pairs_in_range_per_disk"] = round(float(np.sum(_in_range(d, diam, owner[:npairs], nbr[:npairs], Lx, Ly,
                                                                  off))) / n, 3)
    return out


def _in_range(d, diam, i, j, Lx, Ly, off):
    dx, dy = -d[:, 0].copy(), -d[:, 1].copy()
    up, dn = dy > 0.5 * Ly, dy < -0.5 * Ly
    dy[up] -= Ly
    dx[up] -= off
    dy[dn] += Ly
    dx[dn] += off
    dx -= Lx * np.floor(dx / Lx + 0.5)
    return np.hypot(dx, dy) < 0.5 * (diam[i] + diam[j])


def _time_py(f, k=1):
    t = time.perf_counter()
    f(k) if k != 1 else f()
    return time.perf_counter() - t


def profile_case(n: int, noise: str, state0, seconds: float, reps: int, near_list: str = "auto") -> dict:
    spec = scene(n, noise)
    spec["run"] = {**spec["run"], "near_list": near_list}
    sim = Simulation(spec, state=state0)
    sim.run(steps=500, record=False)
    state = sim.state.copy()
    sim = Simulation(spec, state=state)
    hand = Hand(sim, state)
    sim.run(steps=200)
    hand.run(200)
    t = time.perf_counter()
    sim.run(steps=200)
    steps = max(100, int(seconds / ((time.perf_counter() - t) / 200)))
    load0 = os.getloadavg()[0]
    t_fw, t_hand = [], []
    b0, s0 = int(sim._nl[2]), sim.steps_run
    for _ in range(reps):
        t = time.perf_counter()
        sim.run(steps=steps)
        t_fw.append(time.perf_counter() - t)
        t = time.perf_counter()
        hand.run(steps)
        t_hand.append(time.perf_counter() - t)
    builds_per_step = (int(sim._nl[2]) - b0) / (sim.steps_run - s0)
    fw = float(np.median(t_fw)) / steps
    hd = float(np.median(t_hand)) / steps
    # Python around a chunk: run(steps=1) against the per-step time
    t1 = min(_time_py(lambda: sim.run(steps=1)) for _ in range(200))
    states = []
    for _ in range(16):
        sim.run(steps=3, record=False)
        states.append(sim.state.positions.copy())
    p = parts(sim, np.array(states))
    ns = 1e9 / n
    res = {"case": f"N{n}-{noise}", "N": n, "near_list": bool(sim.near_list), "framework_ns": round(fw * ns, 2), "hand_ns": round(hd * ns, 2),
           "ratio_hand_over_framework": round(hd / fw, 3),
           "framework_ns_min": round(min(t_fw) / steps * ns, 2), "hand_ns_min": round(min(t_hand) / steps * ns, 2),
           "steps_per_segment": steps, "segments": reps, "builds_per_1000_steps": round(1000 * builds_per_step, 2)}
    res.update({k: v for k, v in p.items() if k.startswith("pairs_")})
    every = spec["observers"][0]["every"]
    res.update({f"call_{k}_ns_per_disk": round(v * ns, 2) for k, v in p.items() if not k.startswith("pairs_")})
    if "forces_near" not in p:  # the breakdown of a loop whose non-sampling steps all use forces_fast
        part = {"forces_fast": p["forces_fast"] * (1 - 1 / every), "forces_sampling": p["forces"] / every,
                "noise": p.get("noise", 0.0), "build": p["build"] * builds_per_step}
        part["move_and_rest"] = fw - sum(part.values())
        res.update({f"part_{k}_ns": round(v * ns, 2) for k, v in part.items()})
    res["chunk_call_overhead_us"] = round((t1 - fw) * 1e6, 1)
    res["loadavg_1min"] = round(0.5 * (load0 + os.getloadavg()[0]), 2)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0, help="per segment and implementation")
    ap.add_argument("--noise", nargs="+", default=["brownian", "none"], choices=["brownian", "none"])
    ap.add_argument("--near-list", default="auto", choices=["auto", "on", "off"], help="run.near_list of the scene")
    args = ap.parse_args(argv)
    state0 = initial_state(parse_scene(scene(args.n, "none")))
    for noise in args.noise:
        print(json.dumps(profile_case(args.n, noise, state0, args.seconds, args.reps, args.near_list)), flush=True)
    print(json.dumps({"floor": floor_numbers(), "loadavg_1min": round(os.getloadavg()[0], 2)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
