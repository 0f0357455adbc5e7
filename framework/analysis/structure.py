"""Structure and single-particle dynamics from trajectories: non-affine MSD, cage time, g(h).

numpy only. The inputs are the frames of the ``trajectory`` observer (see
:func:`trajectory_arrays`): wrapped positions (frames, disks, 2) with y from the mid-plane,
the frame times, and the Lees-Edwards offset of the image above at each frame.

Conventions
-----------
* Lees-Edwards (SPEC 1, ``plugins/boundaries/lees_edwards.py``): the image above is
  displaced by +offset in x; a disk leaving through y = +Ly/2 re-enters at y - Ly with
  x - offset. The offset used at a frame is the one the simulation's minimum image uses at
  that step, so unwrapping is exact at the frames: the disk's true position is its wrapped
  one plus n_y (offset, Ly) + n_x (Lx, 0), the offset counting only modulo Lx.
* Affine flow u = gamma_dot y e_x, y from the mid-plane. The non-affine displacement of a
  disk between two frames is its true displacement less gamma_dot * integral of y(t) dt, the
  integral taken by the trapezoid rule between frames (see :func:`nonaffine_displacements`
  for its error).
* The paper (Trulsson et al., EPL 2015, on Fig. 6c) takes g(h) from positions averaged over
  the cage persistence time, "the inflection point in the single particle diffusion curve
  <r^2> vs t", and reads eps_c off its first peak; it prints neither the normalisation of g
  nor how the inflection is located. The choices made here are stated at each function.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["AveragedFrames", "MSDResult", "TrajectoryError", "cage_time", "first_peak", "first_peak_with_error",
           "gap_distribution", "long_time_diffusion",
           "local_slope", "msd", "nonaffine_displacements", "time_averaged_positions", "trajectory_arrays",
           "wrap_positions"]


class TrajectoryError(ValueError):
    """Frames that cannot be unwrapped (too far apart) or are not evenly spaced."""


def _offsets(offsets, frames: int) -> np.ndarray:
    if offsets is None:
        return np.zeros(frames)
    off = np.broadcast_to(np.asarray(offsets, dtype=float), (frames,))
    return np.array(off)


def _frames_of(sim):
    """The Dataset part of the Simulation's observer that records frames (``positions`` on
    ``frame``), with the cell's attributes; an empty Dataset when none does."""
    import xarray as xr

    from rheosim.core.dataset_parts import DatasetParts

    for obs in sim.spec.observers:
        parts = DatasetParts()
        obs.dataset(sim.samples[obs.kind], sim, parts)
        if "positions" in parts.data and "frame_time" in parts.coords:
            return xr.Dataset(parts.data, coords=parts.coords,
                              attrs={"Lx": sim.state.Lx, "Ly": sim.state.Ly, "shear_rate": sim.gamma_dot})
    return xr.Dataset()


def trajectory_arrays(source) -> dict:
    """The arrays the functions here take, from a Simulation run with the ``trajectory``
    observer or from its results Dataset: ``positions`` (F, N, 2), ``times`` (F,),
    ``offsets`` (F,), ``strains`` (F,), ``diameters`` (N,), ``Lx``, ``Ly``, ``shear_rate``."""
    ds = _frames_of(source) if hasattr(source, "samples") else source
    if "positions" not in ds or "frame_time" not in ds.coords:
        raise KeyError("this Dataset has no trajectory: add an observer {kind = 'trajectory'} to the scene")
    pos = np.asarray(ds["positions"].values)
    return {"positions": pos.reshape(pos.shape[-3:]), "times": np.asarray(ds["frame_time"].values),
            "offsets": np.asarray(ds["frame_offset"].values), "strains": np.asarray(ds["frame_strain"].values),
            "diameters": np.asarray(ds["diameters"].values).reshape(-1), "Lx": float(ds.attrs["Lx"]),
            "Ly": float(ds.attrs["Ly"]), "shear_rate": float(ds.attrs["shear_rate"])}


def wrap_positions(positions, Lx: float, Ly: float, offset: float = 0.0, periodic_y: bool = True) -> np.ndarray:
    """Positions (..., 2) brought into [-Lx/2, Lx/2) x [-Ly/2, Ly/2) with the Lees-Edwards rule
    (any number of cells away: each crossing of y = +Ly/2 shifts x by -offset)."""
    p = np.array(positions, dtype=float, copy=True)
    if periodic_y:
        ny = np.floor(p[..., 1] / Ly + 0.5)
        p[..., 1] -= ny * Ly
        p[..., 0] -= ny * offset
    p[..., 0] -= Lx * np.floor(p[..., 0] / Lx + 0.5)
    return p


def nonaffine_displacements(positions, times, Lx: float, Ly: float, shear_rate: float = 0.0, offsets=None,
                            periodic_y: bool = True, max_step_fraction: float = 0.25) -> np.ndarray:
    """Cumulative non-affine displacement u_i(t_k) - u_i(t_0) of every disk, shape (F, N, 2).

    positions: wrapped frames (F, N, 2) [d]; times (F,); offsets (F,) the Lees-Edwards offset
    of the image above at each frame (None: 0, a periodic or walled cell; only its value modulo
    Lx matters, so the wrapped offset is as good as strain * Ly); periodic_y False for walls
    (whose bulk shear rate is the measured one, ``shear_rate_bulk``, not 2V/Ly).

    Between consecutive frames the y step is the minimum image dy (|dy| < Ly/2), which gives
    the number of crossings dn = -round(dy_raw/Ly) of y = +Ly/2; the x step is then
    x_{k+1} + dn * offset_{k+1} - x_k less the affine part gamma_dot (t_{k+1} - t_k)
    (y_k + y_k + dy)/2, reduced modulo Lx. Steps are assumed shorter than half the cell;
    since a longer one is aliased and cannot be told apart, any reconstructed component larger
    than ``max_step_fraction`` of the cell raises TrajectoryError (frames too far apart).

    Error of the affine part: the trapezoid is exact for y(t) linear between frames; otherwise
    the error is gamma_dot * integral of (y - its chord) dt, O(gamma_dot dt_f dy) for a
    frame spacing dt_f and a y excursion dy. For diffusion with coefficient D it has zero mean
    and variance gamma_dot^2 D dt_f^3 / 6 per interval, independent between intervals: the
    non-affine MSD comes out as 4 D t (1 + (gamma_dot dt_f)^2 / 24); keep gamma_dot dt_f << 1.
    """
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 3 or pos.shape[-1] != 2:
        raise ValueError(f"positions must have shape (frames, disks, 2), got {pos.shape}")
    t = np.asarray(times, dtype=float)
    frames = pos.shape[0]
    if t.shape != (frames,):
        raise ValueError(f"times must have shape ({frames},), got {t.shape}")
    off = _offsets(offsets, frames)
    out = np.zeros_like(pos)
    if frames < 2:
        return out
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise TrajectoryError("frame times must increase")
    dy = pos[1:, :, 1] - pos[:-1, :, 1]
    if periodic_y:
        cross = np.round(dy / Ly)  # -1: crossed y = +Ly/2 upward (y dropped by Ly)
        dy = dy - cross * Ly
        dx = pos[1:, :, 0] - pos[:-1, :, 0] - cross * off[1:, None]
    else:
        dx = pos[1:, :, 0] - pos[:-1, :, 0]
    dx -= shear_rate * dt[:, None] * (pos[:-1, :, 1] + 0.5 * dy)
    dx -= Lx * np.round(dx / Lx)
    bad_x = np.abs(dx) > max_step_fraction * Lx
    bad_y = np.abs(dy) > max_step_fraction * Ly if periodic_y else np.zeros_like(bad_x)
    if bad_x.any() or bad_y.any():
        k, i = np.argwhere(bad_x | bad_y)[0]
        raise TrajectoryError(
            f"disk {i} moves by ({dx[k, i]:.3g}, {dy[k, i]:.3g}) d relative to the flow between frames {k} and "
            f"{k + 1} (t = {t[k]:.4g} to {t[k + 1]:.4g}), more than {max_step_fraction} of the cell "
            f"({Lx:.4g} x {Ly:.4g}): a step of half the cell or more cannot be unwrapped, so these frames are "
            "too far apart; record the trajectory more often (a smaller `every`), or check that the "
            "offsets and shear_rate given are those of the run")
    out[1:, :, 0] = np.cumsum(dx, axis=0)
    out[1:, :, 1] = np.cumsum(dy, axis=0)
    return out


@dataclass(frozen=True)
class MSDResult:
    """Mean-square displacement at lag times ``lags`` (excluding lag 0), its standard error,
    and the per-disk curves (N, lags) it was averaged from."""

    lags: np.ndarray
    msd: np.ndarray
    stderr: np.ndarray
    per_disk: np.ndarray


def _uniform_spacing(times: np.ndarray) -> float:
    dt = np.diff(times)
    if dt.size == 0:
        raise TrajectoryError("need at least two frames")
    if np.any(np.abs(dt - dt.mean()) > 1e-6 * abs(dt.mean())):
        raise TrajectoryError("frames are not evenly spaced in time: the MSD averages over time origins "
                              "at fixed lags and needs a constant frame interval")
    return float(dt.mean())


def msd(disp, times, max_lag: int | None = None, remove_drift: bool = False) -> MSDResult:
    """Non-affine mean-square displacement <|u(t0 + t) - u(t0)|^2> against lag t.

    disp: cumulative displacements (F, N, 2) from :func:`nonaffine_displacements`; times:
    evenly spaced frame times (F,). The average runs over every time origin t0 and every disk
    (per disk by FFT, O(N F log F)). ``remove_drift`` subtracts the centre of mass first
    (under Brownian noise the centre of mass itself diffuses, with 4 D t / N).

    Error bar: each disk's origin-averaged curve is one sample; stderr = std over disks /
    sqrt(N). This treats disks as independent (exact for free particles; an underestimate in
    a dense system, whose disks move together) and includes the scatter from the finite run.
    """
    u = np.asarray(disp, dtype=float)
    t = np.asarray(times, dtype=float)
    step = _uniform_spacing(t)
    frames, n, _ = u.shape
    if remove_drift:
        u = u - u.mean(axis=1, keepdims=True)
    max_lag = frames - 1 if max_lag is None else min(int(max_lag), frames - 1)
    # per disk: MSD(m) = (S1(m) - 2 S2(m)) / (F - m), S2 the autocorrelation via FFT
    size = 1 << int(2 * frames - 1).bit_length()
    m = np.arange(frames)
    per = np.empty((n, max_lag))
    block = max(1, 2_000_000 // size)  # disks per FFT batch (bounded memory)
    for a in range(0, n, block):
        b = min(n, a + block)
        s2 = np.zeros((b - a, frames))
        sq = np.zeros((b - a, frames + 1))
        for c in range(2):
            x = u[:, a:b, c].T  # (disks, F)
            f = np.fft.rfft(x, n=size, axis=1)
            s2 += np.fft.irfft(f * f.conj(), n=size, axis=1)[:, :frames]
            sq[:, 1:] += np.cumsum(x * x, axis=1)
        # S1(m) = sum_{k=0}^{F-1-m} (|x_{k+m}|^2 + |x_k|^2), S2(m) = sum_k x_k . x_{k+m}
        s1 = (sq[:, frames][:, None] - sq[:, m]) + sq[:, frames - m]
        per[a:b] = np.maximum((s1 - 2.0 * s2) / (frames - m)[None, :], 0.0)[:, 1:max_lag + 1]
    mean = per.mean(axis=0)
    err = per.std(axis=0, ddof=1) / math.sqrt(n) if n > 1 else np.full_like(mean, np.nan)
    return MSDResult(lags=step * np.arange(1, max_lag + 1), msd=mean, stderr=err, per_disk=per)


def local_slope(lags, msd_values, points_per_decade: int = 20, window_decades: float = 0.2):
    """The local exponent alpha(t) = d ln MSD / d ln t: (t, alpha) on a log-spaced grid.

    ln MSD is interpolated onto ``points_per_decade`` points per decade of t and alpha is the
    slope of a straight-line fit over ``window_decades`` around each point (which smooths the
    noise of long lags, where few origins are averaged).
    """
    t = np.asarray(lags, dtype=float)
    y = np.asarray(msd_values, dtype=float)
    good = (t > 0) & (y > 0) & np.isfinite(y)
    t, y = t[good], y[good]
    if t.size < 3:
        raise ValueError("need at least three positive MSD points")
    lx, ly = np.log10(t), np.log(y)
    grid = np.arange(lx[0], lx[-1] + 1e-12, 1.0 / points_per_decade)
    if grid.size < 3:
        raise ValueError("the lags span less than 0.3 decade: too short a range for a local slope")
    lg = np.interp(grid, lx, ly)
    half = max(1, int(round(0.5 * window_decades * points_per_decade)))
    alpha = np.empty(grid.size)
    for k in range(grid.size):
        a, b = max(0, k - half), min(grid.size, k + half + 1)
        xs = grid[a:b] * math.log(10.0)
        alpha[k] = np.polyfit(xs, lg[a:b], 1)[0]
    return 10.0 ** grid, alpha


def long_time_diffusion(disp, times, segments: int = 5, window=(0.1, 0.25)) -> tuple[float, float]:
    """The long-time self-diffusion coefficient D_L [d^2/time] and its standard error.

    The run is cut into ``segments`` consecutive pieces of equal length T_s, independent to the
    extent that T_s is long against the structural relaxation. In each, the MSD (centre of mass
    removed, :func:`msd`) is fitted by 4 D t + c over the lags ``window`` x T_s (long after the
    cage, short enough to keep many time origins). D_L is the mean of the pieces' D, its error
    their scatter / sqrt(segments): disks that move together do not shrink it, unlike the MSD's
    per-disk error bar."""
    u = np.asarray(disp, dtype=float)
    t = np.asarray(times, dtype=float)
    frames = u.shape[0] // segments
    if segments < 2 or frames < 20:
        raise TrajectoryError(f"{u.shape[0]} frames cannot make {segments} segments of at least 20")
    ds = []
    for k in range(segments):
        piece = slice(k * frames, (k + 1) * frames)
        res = msd(u[piece], t[piece], remove_drift=True)
        span = t[piece][-1] - t[piece][0]
        sel = (res.lags >= window[0] * span) & (res.lags <= window[1] * span)
        if sel.sum() < 3:
            raise TrajectoryError(f"the window {window} of T_s = {span:.3g} holds fewer than 3 lags: sample more often")
        slope = np.polyfit(res.lags[sel], res.msd[sel], 1)[0]
        ds.append(slope / 4.0)
    ds = np.asarray(ds)
    return float(ds.mean()), float(ds.std(ddof=1) / math.sqrt(segments))


def cage_time(lags, msd_values, min_contrast: float = 0.05, points_per_decade: int = 20,
              window_decades: float = 0.2) -> float:
    """The cage persistence time: the inflection point of ln MSD against ln t.

    It is where the local slope alpha = d ln MSD / d ln t (:func:`local_slope`) is smallest
    between the short-time regime and the long-time (diffusive) regime, the minimum refined by
    a parabola through the three grid points around it. The minimum must be interior: alpha
    must rise again by at least ``min_contrast`` on both sides of it. Otherwise ValueError: a
    curve whose slope only falls (a plateau not yet left: run longer) or only rises (no cage,
    or frames too coarse to see the short-time regime) has no inflection in the data.
    """
    t, alpha = local_slope(lags, msd_values, points_per_decade, window_decades)
    k = int(np.argmin(alpha))
    left = alpha[:k].max() if k > 0 else -np.inf
    right = alpha[k + 1:].max() if k < alpha.size - 1 else -np.inf
    if left - alpha[k] < min_contrast or right - alpha[k] < min_contrast:
        side = "short" if left - alpha[k] < min_contrast else "long"
        raise ValueError(
            f"no inflection of ln MSD vs ln t between t = {t[0]:.3g} and {t[-1]:.3g}: the local slope "
            f"d ln MSD/d ln t is smallest ({alpha[k]:.3f}) at t = {t[k]:.3g} without rising by "
            f"{min_contrast} on its {side}-time side (slopes {alpha.min():.3f}..{alpha.max():.3f}). "
            + ("Sample the trajectory more often to resolve the short-time regime."
               if side == "short" else "Run longer, so that the MSD leaves its plateau."))
    lt = np.log(t)
    if 0 < k < alpha.size - 1:
        a0, a1, a2 = alpha[k - 1:k + 2]
        denom = a0 - 2 * a1 + a2
        shift = 0.5 * (a0 - a2) / denom if denom > 0 else 0.0
        step = lt[1] - lt[0]
        return float(math.exp(lt[k] + shift * step))
    return float(t[k])


@dataclass(frozen=True)
class AveragedFrames:
    """Configurations averaged over windows: positions (W, N, 2) wrapped at the offset of
    their reference frame, those offsets (W,), the reference times (W,) and frame indices."""

    positions: np.ndarray
    offsets: np.ndarray
    times: np.ndarray
    frames: np.ndarray


def time_averaged_positions(positions, times, Lx: float, Ly: float, window: float, shear_rate: float = 0.0,
                            offsets=None, periodic_y: bool = True) -> AveragedFrames:
    """Positions averaged over consecutive, non-overlapping windows of ``window`` time (the cage
    time, for the paper's g(h)), in the frame that moves with the affine flow.

    Each window of m = max(1, round(window / frame interval)) frames has a reference frame r
    (its middle frame); the averaged position is r_i(t_r) + <u_i> - u_i(t_r), u the non-affine
    displacement (:func:`nonaffine_displacements`): the affine motion during the window is
    taken out, so the configuration belongs to the cell as sheared at t_r, whose offset is
    returned with it. A trailing incomplete window is dropped.
    """
    pos = np.asarray(positions, dtype=float)
    t = np.asarray(times, dtype=float)
    off = _offsets(offsets, pos.shape[0])
    step = _uniform_spacing(t) if t.size > 1 else window
    m = max(1, int(round(window / step)))
    nwin = pos.shape[0] // m
    if nwin == 0:
        raise ValueError(f"a window of {window:.4g} spans {m} frames but there are only {pos.shape[0]}")
    u = nonaffine_displacements(pos, t, Lx, Ly, shear_rate, off, periodic_y)
    out = np.empty((nwin, pos.shape[1], 2))
    refs = np.arange(nwin) * m + m // 2
    for w in range(nwin):
        r = refs[w]
        mean_u = u[w * m:(w + 1) * m].mean(axis=0)
        out[w] = wrap_positions(pos[r] + mean_u - u[r], Lx, Ly, off[r], periodic_y)
    return AveragedFrames(positions=out, offsets=off[refs], times=t[refs], frames=refs)


def gap_distribution(positions, diameters, Lx: float, Ly: float, offset=0.0, bins=200,
                     h_range: tuple[float, float] = (-0.05, 0.5), normalization: str = "per_disk",
                     periodic_y: bool = True):
    """g(h) of the gaps h = r_ij - (d_i + d_j)/2 [d] (d = 1) over pairs with h in ``h_range``.

    positions (N, 2) or several configurations (W, N, 2) (e.g. :func:`time_averaged_positions`),
    averaged; offset the Lees-Edwards offset of each configuration (scalar or (W,)); bins an
    int or the bin edges. Pairs are found with the Lees-Edwards minimum image (brute force,
    O(N^2) per configuration in blocks). Returns (h, g): bin centres and g.

    Normalisation. ``per_disk`` (default): a density in h, g(h) dh = mean number of
    neighbours of a disk with a gap in [h, h + dh]; its integral over a shell is that shell's
    neighbour count (the coordination number, for the first shell). ``pair``: the same
    divided by rho 2 pi (d_ij + h), rho = N/(Lx Ly), the usual pair-correlation normalisation
    (g -> 1 for uncorrelated disks). The paper calls its g "the pair correlation function"
    without printing a normalisation; its eps_c is the position of the first peak, which the
    normalisation changes only by the slow (d_ij + h) factor.
    """
    pos = np.asarray(positions, dtype=float)
    if pos.ndim == 2:
        pos = pos[None]
    nconf, n, _ = pos.shape
    diam = np.asarray(diameters, dtype=float)
    if diam.shape != (n,):
        raise ValueError(f"diameters must have shape ({n},), got {diam.shape}")
    off = np.broadcast_to(np.asarray(offset, dtype=float), (nconf,))
    if normalization not in ("per_disk", "pair"):
        raise ValueError(f"normalization must be 'per_disk' or 'pair', got {normalization!r}")
    edges = np.asarray(bins, dtype=float) if np.ndim(bins) else np.linspace(*h_range, int(bins) + 1)
    hmax = edges[-1]
    counts = np.zeros(edges.size - 1)
    rho = n / (Lx * Ly)
    block = max(1, 2_000_000 // max(n, 1))
    for c in range(nconf):
        p = pos[c]
        for a in range(0, n, block):
            b = min(n, a + block)
            dx = p[a:b, None, 0] - p[None, :, 0]
            dy = p[a:b, None, 1] - p[None, :, 1]
            if periodic_y:
                sy = np.round(dy / Ly)
                dy = dy - sy * Ly
                dx = dx - sy * off[c]
            dx -= Lx * np.round(dx / Lx)
            dij = 0.5 * (diam[a:b, None] + diam[None, :])
            r = np.sqrt(dx * dx + dy * dy)
            h = r - dij
            jj = np.arange(n)[None, :]
            keep = (jj > np.arange(a, b)[:, None]) & (h < hmax) & (h >= edges[0])
            w = None if normalization == "per_disk" else 1.0 / (2 * math.pi * rho * r[keep])
            counts += np.histogram(h[keep], bins=edges, weights=w)[0]
    g = 2.0 * counts / (nconf * n * np.diff(edges))  # each pair is a neighbour of both disks
    return 0.5 * (edges[1:] + edges[:-1]), g


def first_peak(h, g, min_height: float = 0.5) -> float:
    """Position of the first peak of g(h): the first local maximum at least ``min_height`` times
    the largest value (so a noisy bin before the rise is not taken), refined by a parabola
    through it and its two neighbours. The paper's eps_c (Fig. 6b,c)."""
    h = np.asarray(h, dtype=float)
    g = np.asarray(g, dtype=float)
    if h.size < 3 or not np.any(g > 0):
        raise ValueError("g(h) is empty: no pair has a gap in the binned range")
    top = g.max()
    for k in range(h.size):
        if g[k] < min_height * top:
            continue
        if (k == 0 or g[k] >= g[k - 1]) and (k == h.size - 1 or g[k] >= g[k + 1]):
            if 0 < k < h.size - 1:
                denom = g[k - 1] - 2 * g[k] + g[k + 1]
                shift = 0.5 * (g[k - 1] - g[k + 1]) / denom if denom < 0 else 0.0
                return float(h[k] + shift * (h[k + 1] - h[k]))
            return float(h[k])
    raise ValueError("g(h) has no peak")  # unreachable: the maximum qualifies


def first_peak_with_error(h, g_per_config, n_boot: int = 400, seed: int = 0) -> tuple[float, float]:
    """First peak of the mean of several configurations' g(h) (rows of ``g_per_config``), and
    its standard error [units of h]: the spread of the peak over bootstrap resamples of the
    configurations (the parabola of :func:`first_peak` resolves the peak within a bin). With one
    configuration there is nothing to resample, and the error is NaN. Correlated configurations
    (windows shorter than the cage time) make the error too small: average over the cage time
    first (:func:`time_averaged_positions`)."""
    gc = np.atleast_2d(np.asarray(g_per_config, dtype=float))
    h = np.asarray(h, dtype=float)
    peak = first_peak(h, gc.mean(axis=0))
    if gc.shape[0] < 2:
        return peak, math.nan
    rng = np.random.default_rng(seed)
    boot = np.empty(n_boot)
    for b in range(n_boot):
        pick = rng.integers(0, gc.shape[0], gc.shape[0])
        try:
            boot[b] = first_peak(h, gc[pick].mean(axis=0))
        except ValueError:
            boot[b] = math.nan
    return peak, float(np.nanstd(boot, ddof=1))
