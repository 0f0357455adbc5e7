"""The benchmark scene written by hand, in one Numba function, without the framework.

Scene: N disks in a Lees-Edwards cell sheared at gamma_dot, harmonic contacts k_n (d_ij - r),
uniform drag zeta, Euler-Maruyama with the counter-based noise ``rheosim.core.rng.normal_pairs``
(or no noise), the stress tensor sampled every ``every`` steps. It uses the same half pair
list (``rheosim.geometry.neighbours.build_pairs``) and the same rebuild criterion as the framework,
and the same arithmetic in the same order, so from the same state it gives the same
positions, bit for bit. Everything else (minimum image, force, integration, wrapping, box
motion, stress) is written out inline, the straightforward way: one pass over every listed
pair. It keeps the framework's two safety checks (largest overlap, largest step), so that
both do the same work.

``box`` holds [Lx, Ly, offset, strain, strain_at_build] and ``nl`` [rebuild needed, builds];
both are updated in place, so consecutive calls continue one trajectory.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from rheosim.geometry.neighbours import build_pairs
from rheosim.core.rng import normal_pairs


@njit(cache=True)
def run_hand(nsteps, step0, pos, diam, start, nbr, delta, ref_y, force, box, nl, gdot, dt, zeta,
             kn, skin, r_list, noisy, key, noise_amp, every, stress_out, max_step, min_ratio):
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
    kicks = np.empty((n, 2))
    row = 0
    status = 0
    done = 0
    for s in range(nsteps):
        step = step0 + s
        # neighbour list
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
        sample = step % every == 0
        # pair forces (and the stress on sample steps)
        for i in range(n):
            force[i, 0] = 0.0
            force[i, 1] = 0.0
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        rmin = math.inf
        for i in range(n):
            xi = pos[i, 0]
            yi = pos[i, 1]
            di = diam[i]
            fxi = 0.0
            fyi = 0.0
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                dx = xi - pos[j, 0]
                dy = yi - pos[j, 1]
                # Lees-Edwards minimum image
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
                if sample:
                    sxx += fx * dx
                    sxy += fx * dy
                    syy += fy * dy
            force[i, 0] += fxi
            force[i, 1] += fyi
        if rmin < min_ratio:
            status = 3
            break
        # Euler-Maruyama step; the step's noise drawn for all disks at once (vectorized)
        if noisy:
            normal_pairs(key, step, 0, kicks)
        # the offset of t + dt: the new positions are wrapped with it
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
            if noisy:
                ddx += noise_amp * kicks[i, 0]
                ddy += noise_amp * kicks[i, 1]
            if not (abs(ddx - gdot * y * dt) < max_step and abs(ddy) < max_step):
                status = 2
                break
            delta[i, 0] += ddx - gdot * ref_y[i] * dt
            delta[i, 1] += ddy
            d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
            if d2 > maxd2:
                maxd2 = d2
            # wrap, crossing y shifts x by the offset (of t + dt)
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
        # the image above moves with the shear
        strain += gdot * dt
        off += gdot * dt * Ly
        if off >= 0.5 * Lx:
            off -= Lx
        elif off < -0.5 * Lx:
            off += Lx
        if sample:
            stress_out[row, 0] = sxx * inv_area
            stress_out[row, 1] = sxy * inv_area
            stress_out[row, 2] = syy * inv_area
            row += 1
        done += 1
        g = abs(strain - strain_build)
        if 2.0 * math.sqrt(maxd2) + r_list * (1.0 - (math.sqrt(1.0 + 0.25 * g * g) - 0.5 * g)) >= skin:
            nl[0] = 1
    box[2] = off
    box[3] = strain
    box[4] = strain_build
    return status, done, row
