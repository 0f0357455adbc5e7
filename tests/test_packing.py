"""Initial states: area fraction, overlaps (checked by brute force), walls, reproducibility."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from rheosim.geometry.packing import Packing, draw_diameters, periodic_packing, wall_packing


def largest_overlap(pos, diam, Lx, Ly=None, rows=None, cols=None):
    """Largest (d_ij - r_ij)/d_ij over pairs (rows x cols, default all i < j), minimum image in
    x and, when Ly is given, in y. Brute force O(N^2) in numpy, independent of the cell list."""
    rows = np.arange(len(diam)) if rows is None else rows
    cols = rows if cols is None else cols
    dx = pos[rows, 0][:, None] - pos[cols, 0][None, :]
    dy = pos[rows, 1][:, None] - pos[cols, 1][None, :]
    dx -= Lx * np.round(dx / Lx)
    if Ly is not None:
        dy -= Ly * np.round(dy / Ly)
    dij = 0.5 * (diam[rows][:, None] + diam[cols][None, :])
    ov = (dij - np.hypot(dx, dy)) / dij
    if cols is rows:
        ov = ov[np.triu_indices(len(rows), k=1)]
    return float(ov.max())


def mobile_area(p):
    d = p.diameters[p.wall == 0]
    return float(np.sum(np.pi * d * d / 4.0))


# ----------------------------------------------------------------------------- periodic


@pytest.mark.parametrize("n, phi, aspect", [(400, 0.3, 1.0), (400, 0.7, 2.0), (800, 0.82, 1.0),
                                            (600, 0.84, 0.5)])
def test_periodic_phi_and_overlaps(n, phi, aspect):
    p = periodic_packing(n, phi, seed=3, aspect=aspect)
    assert isinstance(p, Packing)
    assert p.positions.shape == (n, 2) and p.positions.dtype == np.float64
    assert p.diameters.shape == (n,) and p.wall.dtype == np.int8 and not p.wall.any()
    assert p.Ly == pytest.approx(aspect * p.Lx, rel=1e-14)
    assert p.area == pytest.approx(p.Lx * p.Ly, rel=1e-14)
    assert abs(mobile_area(p) / (p.Lx * p.Ly) - phi) < 1e-12
    assert abs(p.phi - phi) < 1e-12
    x, y = p.positions.T
    assert np.all((x >= -p.Lx / 2) & (x < p.Lx / 2))
    assert np.all((y >= -p.Ly / 2) & (y < p.Ly / 2))
    assert largest_overlap(p.positions, p.diameters, p.Lx, p.Ly) < 0.01


def test_periodic_tighter_bound():
    p = periodic_packing(500, 0.8, seed=5, max_overlap=1e-3)
    assert largest_overlap(p.positions, p.diameters, p.Lx, p.Ly) < 1e-3


def test_reproducible_bitwise_and_seed_dependent():
    a = periodic_packing(300, 0.82, seed=11)
    b = periodic_packing(300, 0.82, seed=11)
    c = periodic_packing(300, 0.82, seed=12)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.diameters.tobytes() == b.diameters.tobytes()
    assert (a.Lx, a.Ly, a.phi) == (b.Lx, b.Ly, b.phi)
    assert not np.array_equal(a.diameters, c.diameters)
    assert not np.array_equal(a.positions, c.positions)
    w1 = wall_packing(300, 0.8, seed=11)
    w2 = wall_packing(300, 0.8, seed=11)
    assert w1.positions.tobytes() == w2.positions.tobytes()
    assert w1.diameters.tobytes() == w2.diameters.tobytes()
    w3 = wall_packing(300, 0.8, seed=12)
    assert not np.array_equal(w1.positions[:300], w3.positions[:300])


def test_packing_is_read_only():
    p = periodic_packing(50, 0.5, seed=0)
    with pytest.raises(ValueError):
        p.positions[0, 0] = 0.0
    with pytest.raises(AttributeError):
        p.phi = 0.1


def test_diameters_uniform():
    d = periodic_packing(5000, 0.6, seed=2024).diameters
    assert d.min() >= 0.5 and d.max() <= 1.5
    assert stats.kstest(d, "uniform", args=(0.5, 1.0)).pvalue > 1e-3
    assert abs(d.mean() - 1.0) < 4 * math.sqrt(1 / 12 / 5000)
    e = draw_diameters(5000, np.random.default_rng(7), 0.8, 1.2)
    assert e.min() >= 0.8 and e.max() <= 1.2
    assert stats.kstest(e, "uniform", args=(0.8, 0.4)).pvalue > 1e-3


def test_stratified_sizes_match_the_distribution_and_each_disk_is_still_uniform():
    # one draw per slice of [0.5, 1.5]: the sample mean is 1 within (1/sqrt(12)) n^-3/2 (here
    # 1e-4 at n = 200), against 0.02 for independent draws; each d_i is marginally uniform
    n = 200
    strat = np.array([draw_diameters(n, np.random.default_rng(s)) for s in range(400)])
    indep = np.array([draw_diameters(n, np.random.default_rng(s), sizes="independent") for s in range(400)])
    assert strat.mean(axis=1).std() < 3 * math.sqrt(1 / 12) * n**-1.5
    assert indep.mean(axis=1).std() == pytest.approx(math.sqrt(1 / 12 / n), rel=0.1)
    assert np.array_equal(np.floor((np.sort(strat[0]) - 0.5) * n), np.arange(n))  # one per slice
    assert stats.kstest(strat[:, 0], "uniform", args=(0.5, 1.0)).pvalue > 1e-3  # disk 0 over seeds
    # second moment too: <d^2> = 13/12 for uniform [0.5, 1.5]
    assert np.abs((strat**2).mean(axis=1) - 13 / 12).max() < 1e-3
    with pytest.raises(ValueError, match="sizes: must be one of"):
        draw_diameters(10, np.random.default_rng(0), sizes="sorted")


def test_jammed_phi_is_refused():
    with pytest.raises(ValueError, match=r"^phi: .*jam"):
        periodic_packing(100, 0.89, seed=1)


# ----------------------------------------------------------------------------- walls


def wall_rows_gap(p, side):
    """Largest edge-to-edge gap along x between neighbours of the innermost row of one wall."""
    inner = (p.wall == side) & (np.abs(p.positions[:, 1] - side * p.Ly / 2) < 1e-12)
    x = p.positions[inner, 0]
    d = p.diameters[inner]
    k = np.argsort(x)
    x, d = x[k], d[k]
    gaps = np.diff(np.append(x, x[0] + p.Lx)) - 0.5 * (d + np.roll(d, -1))
    return float(gaps.max())


def covered_inside(p, h=0.005):
    """Area of wall disks inside |y| < Ly/2, by rasterising the two strips next to the planes."""
    total = 0.0
    reach = 0.5 * p.diameters.max()
    xs = np.arange(-p.Lx / 2, p.Lx / 2, h) + h / 2
    for side in (1, -1):
        ys = side * (p.Ly / 2 - (np.arange(0.0, reach, h) + h / 2))
        X, Y = np.meshgrid(xs, ys)
        hit = np.zeros(X.shape, bool)
        for (xw, yw), dw in zip(p.positions[p.wall == side], p.diameters[p.wall == side]):
            dx = X - xw
            dx -= p.Lx * np.round(dx / p.Lx)
            hit |= dx * dx + (Y - yw) ** 2 < dw * dw / 4
        total += hit.sum() * h * h
    return total


@pytest.mark.parametrize("n, phi, kw", [
    (600, 0.82, {}), (400, 0.83, {"seed": 9}), (400, 0.7, {"aspect": 2.0, "wall_layer": 2.6}),
    (300, 0.6, {"dmin": 1.0, "dmax": 1.0}),
    (16, 0.6, {"dmin": 1.0, "dmax": 1.0}),  # a short row: neighbouring wall disks overlap slightly
])
def test_walls(n, phi, kw):
    kw = {"seed": 4, **kw}
    p = wall_packing(n, phi, **kw)
    mob = p.wall == 0
    assert mob.sum() == n == p.n_mobile and np.all(mob[:n]) and not mob[n:].any()
    assert set(np.unique(p.wall[n:])) == {-1, 1}
    d_mob = p.diameters[mob]
    lo, hi = kw.get("dmin", 0.5), kw.get("dmax", 1.5)
    assert p.diameters.min() >= lo and p.diameters.max() <= hi
    assert p.Ly / p.Lx == pytest.approx(kw.get("aspect", 1.0), rel=1.0 / p.Lx**2)  # exact but for cycles
    # phi counts mobile disks over the free area of the band between the wall planes
    assert abs(mobile_area(p) / p.area - phi) < 1e-12 and abs(p.phi - phi) < 1e-12
    assert covered_inside(p) == pytest.approx(p.Lx * p.Ly - p.area, rel=2e-3)
    # geometry: mobile centres inside the band, wall disks at or beyond the planes
    x, y = p.positions.T
    assert np.all((x >= -p.Lx / 2) & (x < p.Lx / 2))
    assert np.all(np.abs(y[mob]) < p.Ly / 2)
    assert np.all(p.wall[~mob] * y[~mob] >= p.Ly / 2 - 1e-12)
    if kw.get("wall_layer", 1.5) > 2.5:  # a second row behind each wall
        assert len(np.unique(np.round(np.abs(y[~mob]), 9))) == 2
    # overlaps: mobile-mobile and mobile-wall (walls are periodic in x only)
    idx = np.arange(len(p.diameters))
    assert largest_overlap(p.positions, p.diameters, p.Lx, rows=idx[mob]) < 0.01
    assert largest_overlap(p.positions, p.diameters, p.Lx, rows=idx[mob], cols=idx[~mob]) < 0.01
    # no leak: every gap of the innermost rows is narrower than the smallest mobile disk
    for side in (1, -1):
        assert wall_rows_gap(p, side) < d_mob.min()


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("kwargs, name", [
    ({"n": 1}, "n"), ({"n": 10.0}, "n"), ({"n": True}, "n"), ({"n": 2, "phi": 0.8}, "n"),
    ({"phi": 0.0}, "phi"), ({"phi": 0.9}, "phi"), ({"phi": -0.1}, "phi"), ({"phi": float("nan")}, "phi"),
    ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"),
    ({"dmin": 1.6}, "dmin"), ({"dmin": 0.0}, "dmin"), ({"dmax": float("inf")}, "dmax"),
    ({"aspect": 0.0}, "aspect"), ({"max_overlap": 0.0}, "max_overlap"), ({"max_overlap": 1.0}, "max_overlap"),
])
@pytest.mark.parametrize("build", [periodic_packing, wall_packing])
def test_bad_input(build, kwargs, name):
    args = {"n": 100, "phi": 0.5, "seed": 0, **kwargs}
    with pytest.raises(ValueError, match=rf"^{name}:"):
        build(**args)


def test_bad_wall_layer_and_rng():
    with pytest.raises(ValueError, match=r"^wall_layer:"):
        wall_packing(100, 0.5, 0, wall_layer=0.0)
    with pytest.raises(ValueError, match=r"^rng:"):
        draw_diameters(10, 42)
    with pytest.raises(ValueError, match=r"^dmin:"):
        draw_diameters(10, np.random.default_rng(0), 1.0, 0.5)


def test_a_scene_above_jamming_is_refused_naming_its_field():
    """Through a scene the packing's refusal is a SpecError on system.phi, before anything runs."""
    from rheosim.runtime.simulation import Simulation
    from rheosim.scene.specs import SpecError

    scene = {"system": {"n": 64, "phi": 0.88, "kT": 1.0, "Pe": 1.0}, "potentials": [{"kind": "harmonic"}],
             "run": {"strain": 1.0}}
    with pytest.raises(SpecError, match=r"^system\.phi: could not relax .* jam .* lower system\.phi, or pass a State"):
        Simulation(scene)
