"""The benchmark scene written as lean as one can by hand: the bound the framework is measured against.

Scene (as :mod:`hand_fused`): N disks in a Lees-Edwards cell sheared at gamma_dot, harmonic
contacts k_n (d_ij - r), uniform drag zeta, Euler-Maruyama with the counter-based noise of
``rheosim.core.rng`` (or no noise), the stress tensor sampled every ``every`` steps, the largest
overlap and the largest step checked at every step.

What makes it lean:

* the half pair list of ``build_pairs`` (each pair once; the same list, hence the same force
  sums, as the framework's serial loop), rebuilt on the framework's skin criterion;
* one function per chunk of steps; every work array allocated once per call, none per step;
* on the steps that sample nothing, the pair pass leaves out the pairs beyond contact. How it does
  so is the ``pair_pass`` argument, because which is fastest depends on the scene (``bench_core`` times all
  five, and takes the fastest as the bound for the case). The argument selects one of:

  - ``PASS_BRANCH``: one pass, r^2 < d_ij^2 tested and the rest skipped (fastest athermal, where
    the contacts change slowly and the test is well predicted);
  - ``PASS_ALL``: one pass, every listed pair evaluated, no test (the force is 0 beyond contact);
  - ``PASS_COMPACT``: the pairs in contact first gathered without a branch (pair by pair, through
    an owner array), then summed;
  - ``PASS_COMPACT_ROWS``: the same, gathered row by row (disk i read once per row);
  - ``PASS_ROWS``: gathered row by row, and each gathered pair's i and j kept, so that the sum
    reads no owner (fastest with Brownian noise, whose contacts flicker);

* the stress sums only on sample steps, in a pass of their own;
* the noise: the Threefry words of every disk first, in a branch-free, vectorised loop into
  preallocated buffers, then the normals into a preallocated kick array (``noise_in_move=True``
  makes them inside the move loop instead: slower, measured); the same stream as
  ``rng.normal_pairs``, bit for bit.

``box`` holds [Lx, Ly, offset, strain, strain_at_build] and ``nl`` [rebuild needed, builds];
both are updated in place, so consecutive calls continue one trajectory. From the same state it
gives the framework's serial loop's positions bit for bit (checked by ``bench_core``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from rheosim.core.rng import _DOM_NORMAL, _DOM_RETRY0, _DOM_RETRY1, _normal_from_word, _tf2x64_13
from rheosim.geometry.neighbours import build_pairs

PASS_BRANCH = 0
PASS_COMPACT = 1
PASS_ALL = 2  # every listed pair evaluated, no test (the force is 0 beyond contact)
PASS_ROWS = 3  # PASS_COMPACT gathering row by row (disk i's coordinates read once per row), i and j kept
PASS_COMPACT_ROWS = 4  # PASS_COMPACT gathering row by row, the pair index kept (i from the owner array)


@njit(inline="always")
def _image(dx, dy, Lx, Ly, off):
    if dy > 0.5 * Ly:
        dy -= Ly
        dx -= off
    elif dy < -0.5 * Ly:
        dy += Ly
        dx += off
    if dx > 0.5 * Lx:
        dx -= Lx
    elif dx < -0.5 * Lx:
        dx += Lx
    return dx, dy


@njit(cache=True, error_model="numpy")
def _stress_pass(pos, diam, start, nbr, force, Lx, Ly, off, kn):
    """Forces of every listed pair and the pair virial sums; return (rmin, sxx, sxy, syy)."""
    n = pos.shape[0]
    rmin = math.inf
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        fxi = 0.0
        fyi = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy = _image(xi - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
            dij = 0.5 * (di + diam[j])
            r = math.sqrt(dx * dx + dy * dy)
            if r < rmin * dij:
                rmin = r / dij
            overlap = dij - r
            f = kn * overlap if overlap > 0.0 else 0.0
            fr = f / r
            fx = fr * dx
            fy = fr * dy
            fxi += fx
            fyi += fy
            force[j, 0] -= fx
            force[j, 1] -= fy
            sxx += fx * dx
            sxy += fx * dy
            syy += fy * dy
        force[i, 0] += fxi
        force[i, 1] += fyi
    return rmin, sxx, sxy, syy


@njit(cache=True, error_model="numpy")
def _branch_pass(pos, diam, start, nbr, force, Lx, Ly, off, kn):
    """Forces of the pairs in contact (a test per listed pair); return rmin over them (inf if none)."""
    n = pos.shape[0]
    rmin = math.inf
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        fxi = 0.0
        fyi = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy = _image(xi - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
            dij = 0.5 * (di + diam[j])
            r2 = dx * dx + dy * dy
            if r2 < dij * dij:
                r = math.sqrt(r2)
                if r < rmin * dij:
                    rmin = r / dij
                fr = kn * (dij - r) / r
                fx = fr * dx
                fy = fr * dy
                fxi += fx
                fyi += fy
                force[j, 0] -= fx
                force[j, 1] -= fy
        force[i, 0] += fxi
        force[i, 1] += fyi
    return rmin


@njit(cache=True, error_model="numpy")
def _all_pass(pos, diam, start, nbr, force, Lx, Ly, off, kn):
    """Forces of every listed pair without a test (0 beyond contact); return rmin."""
    n = pos.shape[0]
    rmin = math.inf
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        fxi = 0.0
        fyi = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy = _image(xi - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
            dij = 0.5 * (di + diam[j])
            r = math.sqrt(dx * dx + dy * dy)
            if r < rmin * dij:
                rmin = r / dij
            overlap = dij - r
            f = kn * overlap if overlap > 0.0 else 0.0
            fr = f / r
            fx = fr * dx
            fy = fr * dy
            fxi += fx
            fyi += fy
            force[j, 0] -= fx
            force[j, 1] -= fy
        force[i, 0] += fxi
        force[i, 1] += fyi
    return rmin


@njit(cache=True, error_model="numpy")
def _compact_pass(pos, diam, owner, start, nbr, sel, scratch, force, Lx, Ly, off, kn, by_rows):
    """Gather the pairs in contact without a branch, then sum their forces; return rmin."""
    m = 0
    if by_rows:
        for i in range(pos.shape[0]):
            xi = pos[i, 0]
            yi = pos[i, 1]
            di = diam[i]
            for k in range(start[i], start[i + 1]):
                ju = np.uint64(nbr[k])
                dx, dy = _image(xi - pos[ju, 0], yi - pos[ju, 1], Lx, Ly, off)
                dij = 0.5 * (di + diam[ju])
                r2 = dx * dx + dy * dy
                mu = np.uint64(m)
                sel[mu] = k
                scratch[mu, 0] = dx
                scratch[mu, 1] = dy
                scratch[mu, 2] = dij
                scratch[mu, 3] = r2
                m += np.int64(r2 < dij * dij)
    else:
        for k in range(start[pos.shape[0]]):
            iu = np.uint64(owner[k])
            ju = np.uint64(nbr[k])
            dx, dy = _image(pos[iu, 0] - pos[ju, 0], pos[iu, 1] - pos[ju, 1], Lx, Ly, off)
            dij = 0.5 * (diam[iu] + diam[ju])
            r2 = dx * dx + dy * dy
            mu = np.uint64(m)
            sel[mu] = k
            scratch[mu, 0] = dx
            scratch[mu, 1] = dy
            scratch[mu, 2] = dij
            scratch[mu, 3] = r2
            m += np.int64(r2 < dij * dij)
    rmin = math.inf
    cur = 0
    cu = np.uint64(0)
    fxi = 0.0
    fyi = 0.0
    for t in range(m):
        k = sel[t]
        i = owner[k]
        ju = np.uint64(nbr[k])
        if i != cur:
            force[cu, 0] += fxi
            force[cu, 1] += fyi
            fxi = 0.0
            fyi = 0.0
            cur = i
            cu = np.uint64(i)
        dx = scratch[t, 0]
        dy = scratch[t, 1]
        dij = scratch[t, 2]
        r = math.sqrt(scratch[t, 3])
        if r < rmin * dij:
            rmin = r / dij
        fr = kn * (dij - r) / r
        fx = fr * dx
        fy = fr * dy
        fxi += fx
        fyi += fy
        force[ju, 0] -= fx
        force[ju, 1] -= fy
    force[cu, 0] += fxi
    force[cu, 1] += fyi
    return rmin


@njit(cache=True, error_model="numpy")
def _rows_pass(pos, diam, start, nbr, sel_i, sel_j, scratch, force, Lx, Ly, off, kn):
    """As _compact_pass, the gather taken row by row (no owner array); return rmin."""
    n = pos.shape[0]
    m = 0
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        for k in range(start[i], start[i + 1]):
            ju = np.uint64(nbr[k])
            dx, dy = _image(xi - pos[ju, 0], yi - pos[ju, 1], Lx, Ly, off)
            dij = 0.5 * (di + diam[ju])
            r2 = dx * dx + dy * dy
            mu = np.uint64(m)
            sel_i[mu] = i
            sel_j[mu] = ju
            scratch[mu, 0] = dx
            scratch[mu, 1] = dy
            scratch[mu, 2] = dij
            scratch[mu, 3] = r2
            m += np.int64(r2 < dij * dij)
    rmin = math.inf
    cur = 0
    cu = np.uint64(0)
    fxi = 0.0
    fyi = 0.0
    for t in range(m):
        i = sel_i[t]
        ju = np.uint64(sel_j[t])
        if i != cur:
            force[cu, 0] += fxi
            force[cu, 1] += fyi
            fxi = 0.0
            fyi = 0.0
            cur = i
            cu = np.uint64(i)
        dx = scratch[t, 0]
        dy = scratch[t, 1]
        dij = scratch[t, 2]
        r = math.sqrt(scratch[t, 3])
        if r < rmin * dij:
            rmin = r / dij
        fr = kn * (dij - r) / r
        fx = fr * dx
        fy = fr * dy
        fxi += fx
        fyi += fy
        force[ju, 0] -= fx
        force[ju, 1] -= fy
    force[cu, 0] += fxi
    force[cu, 1] += fyi
    return rmin


@njit(cache=True, error_model="numpy")
def run_lean(nsteps, step0, pos, diam, start, nbr, delta, ref_y, force, box, nl, gdot, dt, zeta,
             kn, skin, r_list, noisy, key, noise_amp, every, stress_out, max_step, min_ratio, pair_pass,
             noise_in_move):
    """Advance ``nsteps`` steps; return (status, steps done, stress rows written).

    status: 0 fine, 1 pair list overflow (grow ``nbr``), 2 step too large, 3 overlap too large.
    """
    n = pos.shape[0]
    Lx = box[0]
    Ly = box[1]
    off = box[2]
    strain = box[3]
    strain_build = box[4]
    iz = 1.0 / zeta
    inv_area = 1.0 / (Lx * Ly)
    w0s = np.empty(n, dtype=np.uint64)
    w1s = np.empty(n, dtype=np.uint64)
    kicks = np.zeros((n, 2))
    cap = nbr.size
    owner = np.empty(cap, dtype=np.int64)
    sel = np.empty(cap, dtype=np.int64)
    scratch = np.empty((cap, 4))
    k0 = np.uint64(key)
    if nl[0] == 0:
        for i in range(n):
            for k in range(start[i], start[i + 1]):
                owner[k] = i
    row = 0
    status = 0
    done = 0
    for s in range(nsteps):
        step = step0 + s
        if nl[0] != 0:
            count = build_pairs(pos, diam, Lx, Ly, off, True, skin, start, nbr)
            nl[1] += 1
            if count > nbr.size:
                status = 1
                break
            nl[0] = 0
            strain_build = strain
            for i in range(n):
                delta[i, 0] = 0.0
                delta[i, 1] = 0.0
                ref_y[i] = pos[i, 1]
                for k in range(start[i], start[i + 1]):
                    owner[k] = i
        sample = step % every == 0
        for i in range(n):
            force[i, 0] = 0.0
            force[i, 1] = 0.0
        if sample:
            rmin, sxx, sxy, syy = _stress_pass(pos, diam, start, nbr, force, Lx, Ly, off, kn)
            stress_out[row, 0] = sxx * inv_area
            stress_out[row, 1] = sxy * inv_area
            stress_out[row, 2] = syy * inv_area
        elif pair_pass == PASS_COMPACT or pair_pass == PASS_COMPACT_ROWS:
            rmin = _compact_pass(pos, diam, owner, start, nbr, sel, scratch, force, Lx, Ly, off, kn,
                                 pair_pass == PASS_COMPACT_ROWS)
        elif pair_pass == PASS_ROWS:  # owner's array serves as its i column (no other pass reads it in this call)
            rmin = _rows_pass(pos, diam, start, nbr, owner, sel, scratch, force, Lx, Ly, off, kn)
        elif pair_pass == PASS_BRANCH:
            rmin = _branch_pass(pos, diam, start, nbr, force, Lx, Ly, off, kn)
        else:
            rmin = _all_pass(pos, diam, start, nbr, force, Lx, Ly, off, kn)
        if rmin < min_ratio:
            status = 3
            break
        c0 = np.uint64(step)
        if noisy:  # the Threefry words, branch-free (vectorised)
            for i in range(n):
                w0, w1 = _tf2x64_13(c0, np.uint64(i), k0, _DOM_NORMAL)
                w0s[i] = w0
                w1s[i] = w1
            if not noise_in_move:
                for i in range(n):
                    c1 = np.uint64(i)
                    kicks[i, 0] = noise_amp * _normal_from_word(w0s[i], c0, c1, k0, _DOM_RETRY0)
                    kicks[i, 1] = noise_amp * _normal_from_word(w1s[i], c0, c1, k0, _DOM_RETRY1)
        off_next = off + gdot * dt * Ly
        if off_next >= 0.5 * Lx:
            off_next -= Lx
        elif off_next < -0.5 * Lx:
            off_next += Lx
        maxd2 = 0.0
        for i in range(n):
            x = pos[i, 0]
            y = pos[i, 1]
            ddx = dt * (gdot * y + force[i, 0] * iz)
            ddy = dt * (force[i, 1] * iz)
            if noisy and not noise_in_move:
                ddx += kicks[i, 0]
                ddy += kicks[i, 1]
            elif noisy:
                c1 = np.uint64(i)
                ddx += noise_amp * _normal_from_word(w0s[i], c0, c1, k0, _DOM_RETRY0)
                ddy += noise_amp * _normal_from_word(w1s[i], c0, c1, k0, _DOM_RETRY1)
            if not (abs(ddx - gdot * y * dt) < max_step and abs(ddy) < max_step):
                status = 2
                break
            delta[i, 0] += ddx - gdot * ref_y[i] * dt
            delta[i, 1] += ddy
            d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
            if d2 > maxd2:
                maxd2 = d2
            x += ddx
            y += ddy
            if y >= 0.5 * Ly:
                y -= Ly
                x -= off_next
            elif y < -0.5 * Ly:
                y += Ly
                x += off_next
            if x >= 0.5 * Lx or x < -0.5 * Lx:
                x -= Lx * math.floor(x / Lx + 0.5)
                if x >= 0.5 * Lx:
                    x -= Lx
            pos[i, 0] = x
            pos[i, 1] = y
        if status != 0:
            break
        strain += gdot * dt
        off += gdot * dt * Ly
        if off >= 0.5 * Lx:
            off -= Lx
        elif off < -0.5 * Lx:
            off += Lx
        if sample:
            row += 1
        done += 1
        g = abs(strain - strain_build)
        if 2.0 * math.sqrt(maxd2) + r_list * (1.0 - (math.sqrt(1.0 + 0.25 * g * g) - 0.5 * g)) >= skin:
            nl[0] = 1
    box[2] = off
    box[3] = strain
    box[4] = strain_build
    return status, done, row
