"""A multiple-tau correlator (Ramirez, Sukumaran, Vorselaars and Likhtman, J. Chem. Phys. 133,
154103 (2010)) in one float64 array, so that a compiled loop can carry it across chunks.

Level 0 holds the last ``p`` samples and correlates each new sample with them: lags 0 ... p-1
(in sample intervals), exact. Every ``m`` values of level l are averaged into one value of level
l + 1, which correlates it with its own last ``p`` values at lags j m^(l+1), j = p/m ... p-1 (the
smaller lags are level l's). Memory is O(levels p) and the largest lag (p - 1) m^(levels - 1)
samples; a value of level l is the mean of the block of m^l consecutive samples that starts at a
multiple of m^l, so level l's estimate is the lag-j correlation of that block-averaged series,
the direct correlation smoothed by a triangle of half-width m^l (see :func:`smoothing_weights`).

Layout of the array ``q``: a header of HEADER floats (p, m, levels, the block size B, the stress
region's 1/area), then the working block and the committed block, each B floats::

    [0] last step absorbed (-1: none)   [1] samples absorbed   [2] sum x   [3] sum x^2
    heads (levels) | fill counts (levels) | level sums (levels) | level counts (levels)
    shift registers D (levels x p) | correlation sums (levels x p) | pair counts (levels x p)

The committed block is the state at the start of the current chunk: a chunk that stops on a
blow-up is discarded by the Simulation, and the next chunk starts from that state again
(:func:`absorb_sample` rolls the working block back when its first sample is not later than the
last one absorbed).
"""
from __future__ import annotations

import numpy as np
from numba import njit

HEADER = 8  # p, m, levels, B, 1/area of the stress region [1/d^2], spare


def block_size(p: int, levels: int) -> int:
    return 4 + 4 * levels + 3 * levels * p


def new_correlator(p: int, m: int, levels: int) -> np.ndarray:
    """A fresh correlator array (nothing absorbed)."""
    if p < 2 or m < 2 or p % m or levels < 1:
        raise ValueError(f"multiple-tau correlator: need p >= 2, m >= 2, p a multiple of m and levels >= 1; "
                         f"got p = {p}, m = {m}, levels = {levels}")
    size = block_size(p, levels)
    q = np.zeros(HEADER + 2 * size)
    q[0], q[1], q[2], q[3] = p, m, levels, size
    q[HEADER] = q[HEADER + size] = -1.0
    return q


@njit(cache=True)
def correlator_push(q, base, x):
    """Add one sample ``x`` to the block of ``q`` that starts at ``base`` (no chunk bookkeeping)."""
    p = int(q[0])
    m = int(q[1])
    levels = int(q[2])
    q[base + 1] += 1.0
    q[base + 2] += x
    q[base + 3] += x * x
    oh = base + 4
    of = oh + levels
    oa = of + levels
    om = oa + levels
    od = om + levels
    oc = od + levels * p
    on = oc + levels * p
    v = x
    for lev in range(levels):
        h = int(q[oh + lev]) - 1
        if h < 0:
            h += p
        q[oh + lev] = h
        d0 = od + lev * p
        q[d0 + h] = v
        filled = int(q[of + lev]) + 1
        if filled > p:
            filled = p
        q[of + lev] = filled
        jmin = 0 if lev == 0 else p // m
        c0 = oc + lev * p
        n0 = on + lev * p
        for j in range(jmin, filled):
            idx = h + j
            if idx >= p:
                idx -= p
            q[c0 + j] += v * q[d0 + idx]
            q[n0 + j] += 1.0
        q[oa + lev] += v
        q[om + lev] += 1.0
        if q[om + lev] < m:
            return
        v = q[oa + lev] / m
        q[oa + lev] = 0.0
        q[om + lev] = 0.0


@njit(cache=True)
def absorb_sample(q, x, step, first_of_chunk):
    """One sample ``x`` at ``step``. ``first_of_chunk``: commit the working block (or, if the
    previous chunk was abandoned after absorbing samples at or after ``step``, restore it from
    the committed one) before adding the sample."""
    size = int(q[3])
    w0 = HEADER
    c0 = HEADER + size
    if first_of_chunk:
        if step <= q[w0]:
            for k in range(size):
                q[w0 + k] = q[c0 + k]
        else:
            for k in range(size):
                q[c0 + k] = q[w0 + k]
    correlator_push(q, w0, x)
    q[w0] = step


@njit(cache=True)
def stress_correlation_sample(q, sxy, inv_area, step, buf):
    """The stress_correlation observer's sample: S_xy [E/d^2] into the correlator ``q``.
    ``buf`` is the chunk's scratch buffer (zero at the chunk's start): it marks the first sample."""
    first = buf[0, 0] == 0.0
    buf[0, 0] = 1.0
    q[4] = inv_area
    absorb_sample(q, sxy, step, first)


def correlator_result(q: np.ndarray) -> dict:
    """The working block read out: ``lag`` (sample intervals, increasing), ``C`` (the mean product
    at that lag), ``count`` (products averaged), ``level``, ``n`` (samples), ``mean`` and
    ``mean_sq`` of the samples, ``inv_area``. Lags with no product yet are left out."""
    p, m, levels, size = (int(v) for v in q[:4])
    w = q[HEADER:HEADER + size]
    od = 4 + 4 * levels
    oc = od + levels * p
    on = oc + levels * p
    lags, cs, counts, lev_of = [], [], [], []
    for lev in range(levels):
        for j in range(0 if lev == 0 else p // m, p):
            n = w[on + lev * p + j]
            if n > 0:
                lags.append(j * m**lev)
                cs.append(w[oc + lev * p + j] / n)
                counts.append(n)
                lev_of.append(lev)
    n = w[1]
    return {"lag": np.array(lags, dtype=np.int64), "C": np.array(cs), "count": np.array(counts),
            "level": np.array(lev_of, dtype=np.int64), "n": int(n),
            "mean": w[2] / n if n else np.nan, "mean_sq": w[3] / n if n else np.nan, "inv_area": float(q[4])}


def smoothing_weights(block: int) -> tuple[np.ndarray, np.ndarray]:
    """(offsets k, weights): the correlation of block means of ``block`` samples at lag j blocks
    is sum_k w_k C(j block + k), k = -(block - 1) ... block - 1, w_k = (block - |k|)/block^2
    (stationary process)."""
    k = np.arange(-(block - 1), block)
    return k, (block - np.abs(k)) / block**2


def pooled_result(results: list[dict]) -> dict:
    """Several independent runs' :func:`correlator_result` (same correlator shape) as one: the
    products and samples added, so C at each lag is the mean over every run's products. Runs of
    slightly different areas (other packings) pool as A C: the result's C is A C and its
    ``inv_area`` is 1 (A C is what the Green-Kubo integral needs)."""
    k = min(r["lag"].size for r in results)  # the lags every run has reached
    lag = results[0]["lag"][:k]
    if any(np.any(r["lag"][:k] != lag) for r in results):
        raise ValueError("pooled_result: the runs' correlators have different lags (the same points, average "
                         "and levels are needed)")
    results = [{**r, "C": r["C"][:k], "count": r["count"][:k]} for r in results]
    count = sum(r["count"] for r in results)
    n = sum(r["n"] for r in results)
    return {"lag": lag, "C": sum(r["C"] * r["count"] / r["inv_area"] for r in results) / count, "count": count,
            "level": results[0]["level"][:k], "n": n, "mean": sum(r["mean"] * r["n"] for r in results) / n,
            "mean_sq": sum(r["mean_sq"] * r["n"] for r in results) / n,
            "inv_area": 1.0}
