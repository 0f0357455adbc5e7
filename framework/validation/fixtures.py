"""Small scenes and start states for the stability cases: packings, relaxed entropic states,
squeezed overlaps, disk pairs, and the harmonic Hessian's largest eigenvalue."""
from __future__ import annotations

import math

import numpy as np

from rheosim.runtime.simulation import Simulation, initial_state
from rheosim.scene.specs import parse_scene
from rheosim.core.state import State



# ----------------------------------------------------------------------------- scenes and states

def scene(potentials, *, n=64, phi=0.8, kT=1.0, Pe=None, shear_rate=None, noise=True, integrator=None,
          every=10, contacts=True, seed=3, sizes="independent", **run):
    """A scene dict of the TOML shape (stress and contacts observers sampled every ``every`` steps).
    ``sizes`` is "independent", the draws the recorded numbers of docs/stability.md were measured
    with (with the stratified default the seed-3 compressed packing of 64 disks is another one,
    which its 20 000 relaxation steps do not bring to a stable minimum)."""
    system = {"n": n, "phi": phi, "kT": kT, "seed": seed, "sizes": sizes}
    if Pe is not None:
        system["Pe"] = Pe
    else:
        system["shear_rate"] = 0.0 if shear_rate is None else shear_rate
    obs = [{"kind": "stress", "every": every}]
    if contacts:
        obs.append({"kind": "contacts", "every": every})
    d = {"system": system, "potentials": potentials, "observers": obs, "run": {"steps": 1, **run}}
    if noise:
        d["noise"] = {"kind": "brownian"}
    if integrator is not None:
        d["integrator"] = integrator
    return d


def pair_gaps(state: State) -> np.ndarray:
    """Gaps h = r - d_ij of every pair (i < j), Lees-Edwards minimum image (O(N^2); small N only)."""
    p, d = state.positions, state.diameters
    dx = p[:, None, :] - p[None, :, :]
    ny = np.round(dx[..., 1] / state.Ly)
    dx[..., 1] -= state.Ly * ny
    dx[..., 0] -= state.offset * ny
    dx[..., 0] -= state.Lx * np.round(dx[..., 0] / state.Lx)
    r = np.sqrt((dx ** 2).sum(-1))
    iu = np.triu_indices(len(d), 1)
    return (r - 0.5 * (d[:, None] + d[None, :]))[iu]


def max_relative_overlap(state: State) -> float:
    """Largest (d_ij - r)/d_ij over all pairs (negative: no overlap)."""
    d = state.diameters
    iu = np.triu_indices(len(d), 1)
    dij = (0.5 * (d[:, None] + d[None, :]))[iu]
    return float((-pair_gaps(state) / dij).max())


def packing_state(n, phi, seed=3) -> State:
    """The framework's own initial packing of a Lees-Edwards scene."""
    return initial_state(parse_scene(scene([{"kind": "harmonic"}], n=n, phi=phi, Pe=1.0, seed=seed,
                                           contacts=False)))


def relaxed_entropic_state(n, phi, eps_c, seed=3, steps=20_000) -> State:
    """A start without overlaps for entropic_log: the packing relaxed (unsheared, athermal) under
    the generalized entropic force (finite at contact, k_n = 1e4), which opens every contact."""
    st = packing_state(n, phi, seed)
    pre = Simulation(scene([{"kind": "generalized_entropic", "kn": 1e4, "eps_c": eps_c}], n=n, phi=phi,
                           noise=False, contacts=False), state=st)
    pre.run(steps=steps, record=False)
    out = pre.state.copy()
    out.step = 0
    if pair_gaps(out).min() <= 0:
        raise RuntimeError("relaxed_entropic_state: overlaps left")
    return out


def squeezed_state(n, phi, overlap, pairs=4, seed=3) -> State:
    """The packing with ``pairs`` disjoint neighbour pairs pushed together to r = (1 - overlap) d_ij."""
    st = packing_state(n, phi, seed)
    p, d = st.positions, st.diameters
    used: set[int] = set()
    done = 0
    for i in range(n):
        if done == pairs:
            break
        if i in used:
            continue
        dxy = p - p[i]
        dxy -= np.array([st.Lx, st.Ly]) * np.round(dxy / np.array([st.Lx, st.Ly]))
        r = np.hypot(dxy[:, 0], dxy[:, 1])
        r[i] = np.inf
        r[list(used)] = np.inf
        j = int(np.argmin(r))
        dij = 0.5 * (d[i] + d[j])
        unit = dxy[j] / r[j]
        p[j] = p[i] + unit * (1 - overlap) * dij
        p[j] -= np.array([st.Lx, st.Ly]) * np.floor(p[j] / np.array([st.Lx, st.Ly]) + 0.5)
        used.update({i, j})
        # keep the pairs apart from each other: skip the neighbours of i and j
        for k in (i, j):
            dk = p - p[k]
            dk -= np.array([st.Lx, st.Ly]) * np.round(dk / np.array([st.Lx, st.Ly]))
            used.update(np.flatnonzero(np.hypot(dk[:, 0], dk[:, 1]) < 2.0).tolist())
        done += 1
    return State(positions=p, diameters=d, Lx=st.Lx, Ly=st.Ly)


def two_disks(gap, L=10.0) -> State:
    """Two unit disks on the x axis, edge-to-edge gap ``gap`` (negative: overlap)."""
    x = 0.5 * (1.0 + gap)
    return State(positions=[[-x, 0.0], [x, 0.0]], diameters=[1.0, 1.0], Lx=L, Ly=L)


def compressed_state(n=64, seed=3, squeeze=0.97) -> State:
    """A packing above jamming: phi = 0.82 compressed affinely by ``squeeze`` (phi ~ 0.87) and
    relaxed under harmonic contacts (k_n = 1e3, athermal, unsheared); every disk is caged."""
    st = packing_state(n, 0.82, seed)
    st = State(positions=st.positions * squeeze, diameters=st.diameters, Lx=st.Lx * squeeze,
               Ly=st.Ly * squeeze)
    pre = Simulation(scene([{"kind": "harmonic", "kn": 1e3}], n=n, noise=False, contacts=False,
                           integrator={"kind": "euler_maruyama", "dt_fraction": 0.1}), state=st)
    pre.run(steps=20_000, record=False)
    out = pre.state.copy()
    out.step = 0
    return out


def harmonic_hessian_lmax(state: State, kn: float) -> float:
    """Largest eigenvalue of the Hessian of sum_contacts kn (d_ij - r)^2 / 2 [force/length]."""
    p, d = state.positions, state.diameters
    n = len(d)
    H = np.zeros((2 * n, 2 * n))
    for i in range(n):
        for j in range(i + 1, n):
            v = p[i] - p[j]
            v -= np.array([state.Lx, state.Ly]) * np.round(v / np.array([state.Lx, state.Ly]))
            r = math.hypot(*v)
            dij = 0.5 * (d[i] + d[j])
            if r >= dij:
                continue
            u = v / r
            nn = np.outer(u, u)
            k = kn * nn - kn * (dij - r) / r * (np.eye(2) - nn)
            for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
                H[2 * a:2 * a + 2, 2 * b:2 * b + 2] += s * k
    return float(np.linalg.eigvalsh(H)[-1])
