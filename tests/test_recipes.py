"""Figure recipes (recipes/, rheosim.sweeps.recipe_runner, `rheosim recipe`): every recipe's smoke form
runs, writes its picture, its data Dataset and its table, and a second call reuses every point.

The smoke runs (N = 32, two points per sweep, hundredths of a strain) check the software, not
the physics; the physics checks here are the ones such runs allow (signs, mu = tau/P, J =
gammadot/P, the store's grid is the recipe's). The recipes' analyses are checked on synthetic
data with known answers (a Herschel-Bulkley law, a viscosity divergence with Eq. 4).
"""
from __future__ import annotations

import dataclasses
import json
import math
import shutil
import types
from pathlib import Path

import numpy as np

import pytest
import xarray as xr
from rheosim.analysis.fits import get_fit
from rheosim.sweeps.recipe_runner import RecipeError, available, output_paths, run_recipe
from rheosim.recipes import fig1, fig3, fig4, figure_data, paper, shared
from rheosim.recipes import shared as shared_mod

ROOT = Path(__file__).resolve().parents[1]

RECIPES = ["fig1", "fig2", "fig3", "fig4", "fig5", "fig6"]
DATA_VARS = {
    "fig1": ["eta_s", "eta_s_err", "eta_s_B", "eta_s_H", "eta_s_H_law", "eta_s_B_law", "fit_value", "eta_s_B_gk"],
    "fig2": ["eta", "eta_err", "regime", "Pe_low_plateau_end", "Pe_high_plateau_start", "hard_disk", "eta_at_dt",
             "eta_sys", "P_dt_chi2"],
    "fig3": ["eta_B", "eta_B_err", "eta_H", "eta_H_err", "eps_c", "eta_H_law", "eta_B_eq4", "fit_value",
             "eta_B_gk", "eta_B_gk_err", "eta_B_gk_sys", "eta_B_used", "eta_B_source", "eps_c_gk"],
    "fig4": ["mu", "mu_err", "J", "J_err", "mu_reduced", "mu_c_phi", "a_phi", "fit_value", "fit_error",
             "systematic_check"],
    "fig5": ["P_reduced", "P_reduced_err", "P0_reduced", "P0_reduced_err", "P0_law"],
    "fig6": ["eta_sizes", "eta_sizes_err", "eps_c_visc", "eps_c_gh", "g", "cage_time", "msd"],
}
DIMS = {"fig1": ["phi", "Pe"], "fig2": ["system", "phi", "Pe"], "fig3": ["phi"], "fig4": ["system", "phi", "Pe"],
        "fig5": ["system", "phi", "Pe", "phi_zero"], "fig6": ["h", "phi_gaps", "Pe_sizes"]}


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """Every recipe's smoke form, run once (in this process) into one store, as docs/figures.md
    tells a user to: a sweep two figures share runs once (about half of the points here)."""
    root = tmp_path_factory.mktemp("recipes")
    reports = {name: run_recipe(name, root / STORE, "smoke", workers=1) for name in RECIPES}
    return root, reports


STORE = "smoke.zarr"


def _commits(store) -> int:
    n = 0
    for events in (store / "sweeps").glob("*/claims/events.jsonl"):
        n += sum(json.loads(line)["event"] == "commit" for line in events.read_text().splitlines() if line.strip())
    return n


class _HardInputs:
    """Three hard-disk sweeps (dt = 4e-3, 1e-3, 2.5e-4) whose P follows P0 + c dt^(1/2) exactly."""

    DTS = (4e-3, 1e-3, 2.5e-4)

    def __init__(self, p0, c, err, noise=None):
        self.p0, self.c, self.err, self.noise = np.asarray(p0), c, err, noise

    def keys(self):
        return [f"b_{shared.HARD_PART}{i}" for i in range(3)]

    def store(self, key):
        dt = self.DTS[int(key.rsplit(shared.HARD_PART, 1)[1])]
        return types.SimpleNamespace(sweep=types.SimpleNamespace(base={"integrator": {"dt": dt}}))

    def grid(self, key):
        i = int(key.rsplit(shared.HARD_PART, 1)[1])
        p = self.p0 + self.c * self.DTS[i] ** 0.5 + (0 if self.noise is None else self.noise[i])
        shape = ("system", "phi", "Pe")
        coords = {"system": ["brownian"], "phi": [0.73, 0.82], "Pe": [0.1]}
        return xr.Dataset({"P": (shape, p.reshape(1, 2, 1)), "P_err": (shape, np.full((1, 2, 1), self.err)),
                           "wall_time_s": (shape, np.full((1, 2, 1), 10.0 * (i + 1)))}, coords=coords)


def test_fig3_plateaus_say_whether_they_are_hard_disk_points():
    """eta(Pe) with a low-Pe plateau (Pe <= 1e-3), thinning and a high-Pe plateau (Pe >= 1e3) at three
    phi, the Pe <= 1 points hard disks: eta_B's plateau is all hard-disk points, eta_H's none; a
    phi whose low-Pe plateau has one soft point is not marked."""
    pe = 10.0 ** np.arange(-4, 5)
    phi = np.array([0.6, 0.7, 0.8])
    shape = (1, phi.size, pe.size)
    base = np.where(pe <= 0.01, 1.0, np.where(pe >= 100.0, 1e-2, (pe / 0.01) ** -0.5))
    eta = base[None, None, :] * np.array([1.0, 3.0, 10.0])[None, :, None]
    hard = np.broadcast_to(pe <= 1.0, shape).astype(float).copy()
    hard[0, 2, 0] = 0.0  # phi = 0.8, Pe = 1e-4: soft
    dims = ("system", "phi", "Pe")
    grid = xr.Dataset({"eta": (dims, eta), "eta_err": (dims, 1e-3 * eta), "mu": (dims, np.full(shape, 0.3)),
                       "mu_err": (dims, np.full(shape, 0.01)), "J": (dims, np.broadcast_to(pe, shape) * 0.1),
                       "J_err": (dims, np.broadcast_to(pe, shape) * 0.001), "hard_disk": (dims, hard)},
                      coords={"system": ["brownian"], "phi": phi, "Pe": pe})
    out, _ = figure_data.plateau_laws(grid)
    assert (out.regime.sel(Pe=[1e-4, 1e-3]) == "low_pe_plateau").all()
    assert (out.regime.sel(Pe=[1e3, 1e4]) == "high_pe_plateau").all()
    assert out.eta_B_hard_disk.values.tolist() == [True, True, False]
    assert not out.eta_H_hard_disk.any()


def test_hard_disk_points_are_taken_to_dt_zero_by_the_square_root_law():
    """Exact data on P0 + c dt^(1/2): the limit is P0, chi^2 = 0, and the law's systematic error
    is the distance to the dt^0.4 limit (analytic: the 0.4 fit through the same three points)."""
    from rheosim.analysis.rigid_limit import fit_dt_limit
    from rheosim.recipes import figure_data
    p0, c = np.array([14.5, 120.0]), -40.0
    out = figure_data.grid(_HardInputs(p0, c, 0.1), "b").squeeze()
    np.testing.assert_allclose(out.P, p0, rtol=1e-12)
    np.testing.assert_allclose(out.P_dt_chi2, 0.0, atol=1e-18)
    assert out.hard_disk.all() and float(out.wall_time_s[0]) == 60.0
    dense = [fit_dt_limit(_HardInputs.DTS, p0[i] + c * np.sqrt(_HardInputs.DTS), [0.1] * 3, "dense").q_inf
             for i in range(2)]
    np.testing.assert_allclose(out.P_sys, np.abs(p0 - dense), rtol=1e-10)
    assert (out.P_sys > 0.1).all()  # c dt^1/2 = -2.5 at dt = 4e-3: the two laws differ by 0.33
    # the limit's error: sigma of the intercept of a weighted straight line in dt^1/2
    x = np.sqrt(_HardInputs.DTS)
    sxx = np.sum((x - x.mean()) ** 2)
    np.testing.assert_allclose(out.P_err, 0.1 * np.sqrt(1 / 3 + x.mean() ** 2 / sxx), rtol=1e-10)
    # a point with one run missing has no limit (never one from two runs)
    noise = np.zeros((3, 2))
    noise[1, 0] = np.nan
    out = figure_data.grid(_HardInputs(p0, c, 0.1, noise), "b").squeeze()
    assert np.isnan(float(out.P[0])) and np.isfinite(float(out.P[1]))


class _LadderInputs(_HardInputs):
    """Hard-disk sweeps whose finer dts ran only at Pe >= 0.01 (shared.Params.hard_ladder_min_pe):
    P = P0(Pe) (1 - r (dt/1e-3)^(1/2)) with one relative bias r at every Pe of a phi."""

    DTS = (1e-3, 2.5e-4, 6.25e-5)
    PE = {0: [1e-3, 3e-3, 1e-2, 1e-1], 1: [1e-2, 1e-1], 2: [1e-2, 1e-1]}

    def __init__(self, p0, r, err):
        self.p0, self.r, self.err = np.asarray(p0, float), np.asarray(r, float), err  # p0: (phi, Pe of dt_0)

    def grid(self, key):
        i = int(key.rsplit(shared.HARD_PART, 1)[1])
        pe = self.PE[i]
        keep = [self.PE[0].index(v) for v in pe]
        p = self.p0[:, keep] * (1 - self.r[:, None] * (self.DTS[i] / 1e-3) ** 0.5)
        shape, dims = (1, 2, len(pe)), ("system", "phi", "Pe")
        return xr.Dataset({"P": (dims, p.reshape(shape)), "P_err": (dims, self.err * p.reshape(shape)),
                           "wall_time_s": (dims, np.full(shape, 1.0))},
                          coords={"system": ["brownian"], "phi": [0.73, 0.82], "Pe": pe})


def test_points_below_the_ladder_take_its_relative_dt_bias():
    """Runs at dt_0 alone below Pe = 0.01: the limit is P(dt_0) times the ratio P0/P(dt_0) of the
    lowest laddered Pe, exact when the relative bias r is the same at every Pe; their error
    combines the point's and the ratio's (relative errors in quadrature), their systematic error
    is at least TRANSFER_SYS; hd_reference_Pe says which point gave the ratio."""
    p0 = np.array([[10.0, 10.2, 10.5, 13.7], [48.0, 52.0, 59.0, 120.0]])
    r = np.array([0.07, 0.16])
    out = figure_data.grid(_LadderInputs(p0, r, 0.01), "b").squeeze("system")
    np.testing.assert_allclose(out.P.transpose("phi", "Pe"), p0, rtol=1e-12)
    low = out.sel(Pe=[1e-3, 3e-3])
    np.testing.assert_array_equal(low.hd_reference_Pe, 0.01)
    assert np.isnan(out.hd_reference_Pe.sel(Pe=[1e-2, 1e-1])).all()
    ref = out.sel(Pe=0.01)
    k_rel = np.hypot(ref.P_err / ref.P, 0.01)  # the ratio's: the reference's limit and its dt_0 run
    np.testing.assert_allclose(low.P_err / low.P, np.hypot(0.01, k_rel).broadcast_like(low.P), rtol=1e-12)
    np.testing.assert_allclose(low.P_sys / low.P, np.hypot(ref.P_sys / ref.P, figure_data.TRANSFER_SYS)
                               .broadcast_like(low.P), rtol=1e-12)
    assert (low.P_err > ref.P_err * low.P / ref.P).all()  # a transferred point is never more precise
    np.testing.assert_array_equal(out.wall_time_s.sel(Pe=[1e-3, 3e-3]), 1.0)  # its one run's
    np.testing.assert_array_equal(out.wall_time_s.sel(Pe=[1e-2, 1e-1]), 3.0)  # the ladder's three


def test_the_ladder_runs_only_from_its_lowest_pe():
    """hard_ladder_min_pe keeps the finer dts' sweeps to Pe >= it; the coarsest dt runs everywhere."""
    import dataclasses
    p = dataclasses.replace(shared.PARAMS["smoke"], pe=(1e-3, 1e-2, 0.1, 3.0), hard_ladder_min_pe=0.01)
    scan = shared.pe_scan("b", p, {"brownian": shared.brownian(p)}, p.phi_pair, hard=True)
    assert scan["b_lowpe_hd0"].axes()["Pe"] == [1e-3, 1e-2, 0.1]
    assert scan["b_lowpe_hd1"].axes()["Pe"] == scan["b_lowpe_hd2"].axes()["Pe"] == [1e-2, 0.1]
    assert scan["b_highpe"].axes()["Pe"] == [3.0]


def test_discovery_lists_every_figure_with_three_modes():
    recipes = available()
    assert list(recipes) == RECIPES
    for name, rec in recipes.items():
        assert rec.title and "\n" not in rec.title
        assert set(rec.module.MODES) == {"full", "quick", "smoke"}
        # at most 20 smoke points (fig6: its two size scans on the hard-disk dt ladder), in seconds each
        assert 0 < rec.n_points("smoke") <= 20 < rec.n_points("full")


def test_full_mode_uses_the_papers_parameters():
    """The paper's N and stiffness rule, except the Pe <= 1 points of the Brownian scans (hard
    disks, no stiffness, one sweep per dt of the validation's dense ladder) and of the analogue's
    (its rigid limit: entropic_log's generalized_limit form under adaptive_heun, no stiffness), Fig. 6's
    size scans the same way, the unsheared points of Figs. 5 and 6 (both systems at their rigid
    limit, the Brownian under the bridge) and the Green-Kubo points (hard disks under the bridge)."""
    hard_dts = shared.PARAMS["full"].hard_dts
    for name, rec in available().items():
        for key, sw in rec.sweeps("full").items():
            base = sw.base
            n = [v.set.get("system.n") for v in sw.systems.values()]
            sizes = [x for x in n if x] or [base["system"]["n"]]
            assert all(800 <= x <= 1800 for x in sizes), (name, key)
            hard = f"_{shared.HARD_PART}" in key
            limit = base["potentials"][0]["kind"] == "entropic_log"
            if key in ("zero_shear", "gaps"):     # unsheared, both systems at their rigid limit
                assert base["system"]["Pe"] == 0 and "stiffness" not in base
                assert base["potentials"] == [{"kind": "hard_core"}]
                assert base["integrator"]["kind"] == "heyes_melrose_bridge"
                assert sw.systems["brownian"].set == {"noise": {"kind": "brownian"}}
                ana = sw.systems["analogue"].set
                assert ana["potentials"][0]["form"] == "generalized_limit" and "noise" not in ana
                assert ana["integrator"]["kind"] == "adaptive_heun" and sw.systems["analogue"].remove == ["integrator.max_sweeps"]
                continue
            if key.startswith("brownian_gk_"):    # Green-Kubo at rest: hard disks under the bridge
                assert base["system"]["Pe"] == 0 and "stiffness" not in base
                assert base["potentials"] == [{"kind": "hard_core"}]
                assert base["integrator"]["kind"] == "heyes_melrose_bridge"
                assert sw.systems["brownian"].set == {"noise": {"kind": "brownian"}}
                continue
            if limit:                             # the analogue's rigid limit at Pe <= 1
                assert key.startswith(("analogue_pair", "sizes_analogue")) and key.endswith("_lowpe")
                assert base["potentials"][0]["form"] == "generalized_limit" and "stiffness" not in base
                assert base["integrator"]["kind"] == "adaptive_heun" and max(sw.axes()["Pe"]) <= 1
                assert all(label.startswith("analogue") for label in sw.systems)
            elif hard:                            # hard disks: the dt of the ladder, no stiffness
                assert base["potentials"] == [{"kind": "hard_core"}] and "stiffness" not in base
                assert base["integrator"]["kind"] == "heyes_melrose"
                assert base["integrator"]["dt"] == hard_dts[int(key.rsplit(shared.HARD_PART, 1)[1])]
                assert all(label.startswith("brownian") for label in sw.systems) and max(sw.axes()["Pe"]) <= 1
            elif base["system"]["Pe"] > 0:        # sheared: the k_n = 1e4 P rule
                assert base["stiffness"]["kn_over_P"] == 1.0e4, (name, key)
            for label, var in sw.systems.items():
                pots = var.set.get("potentials", base["potentials"])
                noise = var.set.get("noise", base.get("noise"))
                if label.startswith("analogue"):
                    assert pots[0]["kind"] == ("entropic_log" if limit else "generalized_entropic") and noise is None
                elif label.startswith("brownian"):
                    assert pots[0]["kind"] == ("hard_core" if hard else "harmonic") and noise == {"kind": "brownian"}
                else:
                    assert pots[0]["kind"] == "harmonic" and noise is None
    parts = shared.brownian_pair("full")
    assert set(parts) == {f"brownian_pair_{shared.HARD_PART}{i}" for i in range(3)} | {"brownian_pair_highpe"}
    assert hard_dts == (1e-3, 2.5e-4, 6.25e-5)  # docs/validation.md, "Brownian hard disks", phi = 0.82
    pes = sum((sw.axes()["Pe"] for sw in parts.values()), [])
    assert all(sw.axes()["phi"] == [0.73, 0.82] for sw in parts.values())
    assert min(pes) <= 1e-3 and max(pes) >= 100 and max(parts["brownian_pair_lowpe_hd0"].axes()["Pe"]) <= 1
    # the finer dts from Pe = 0.01 up (below, the coarsest dt alone and the transferred bias)
    low = parts["brownian_pair_lowpe_hd0"].axes()["Pe"]
    for i in (1, 2):
        assert parts[f"brownian_pair_lowpe_hd{i}"].axes()["Pe"] == [v for v in low if v >= 0.01]
    # the stress is sampled at the same times whatever dt: 20 samples per strain at Pe = 1
    times = [sw.base["observers"][0]["every"] * sw.base["integrator"]["dt"] for k, sw in parts.items() if "_hd" in k]
    assert times == pytest.approx([0.05] * 3)


@pytest.mark.parametrize("name", RECIPES)
def test_smoke_writes_picture_data_and_table(smoke, name):
    root, reports = smoke
    rep = reports[name]
    assert not rep.failed, rep.failed
    assert rep.ran + rep.done_before == rep.total > 0 and (rep.done_before == 0 or name != RECIPES[0])
    png, txt = output_paths(name, root / STORE)                       # smoke_<name>.png, .txt
    assert rep.png == png and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert rep.txt == txt and rep.table.strip() in txt.read_text()
    data = xr.open_zarr(root / STORE, group=f"figures/{name}", consolidated=False, chunks=None)
    for v in DATA_VARS[name]:
        assert v in data.variables, (name, v, sorted(data.variables))
    for d in DIMS[name]:
        assert d in data.dims, (name, d)
    assert data.attrs["recipe"] == name and data.attrs["recipe_mode"] == "smoke"
    quoted = paper.expanded([str(v) for v in data.fit.values] if "fit" in data.dims else [], name)
    assert len(quoted) >= sum(q.recipe == name for q in paper.QUOTED)  # a per-phi one: once per phi at least
    for q in quoted:  # every number set beside the paper's names a fit the recipe stores
        assert get_fit(data, q.fit) is not None, (name, q.fit)
        assert q.name in rep.table, (name, q.name)


@pytest.mark.parametrize("name", RECIPES)
def test_second_call_reuses_every_point(smoke, name):
    root, reports = smoke
    store = root / STORE
    before = _commits(store)
    assert before == sum(r.ran for r in reports.values())              # each distinct point once
    again = run_recipe(name, store, "smoke", workers=1)
    assert again.ran == 0 and again.done_before == again.total == reports[name].total
    assert _commits(store) == before
    assert again.table == reports[name].table  # same numbers from the same points


def test_store_grid_is_the_recipes_and_stresses_are_consistent(smoke):
    root, _ = smoke
    p = shared.PARAMS["smoke"]
    hard = [(f"{k}_{shared.HARD_PART}{i}", phis, [0.3]) for k, phis in (("brownian_pair", p.phi_pair),
                                                                        ("brownian_map", p.phi_map))
            for i in range(len(p.hard_dts))]
    for key, phis, pes in (("brownian_pair_highpe", p.phi_pair, [3.0]),
                           ("analogue_pair_lowpe", p.phi_pair, [0.3]), ("analogue_pair_highpe", p.phi_pair, [3.0]),
                           ("brownian_map_highpe", p.phi_map, [3.0]), *hard):
        ds = xr.open_zarr(root / STORE / "sweeps" / key, consolidated=False, chunks=None).load()
        assert list(ds.phi.values) == list(phis) and list(ds.Pe.values) == list(pes)
        assert (ds.status == 1).all()
        assert (ds.eta > 0).all() and (ds.P > 0).all() and (ds.tau > 0).all()
        dims = ds.mu.dims
        np.testing.assert_allclose(ds.mu, (ds.tau / ds.P).transpose(*dims), rtol=1e-9)
        np.testing.assert_allclose(ds.J, (ds.Pe * 1.0 / ds.P).transpose(*dims), rtol=1e-9)  # gammadot = Pe kT
        np.testing.assert_allclose(ds.eta, (ds.tau / ds.Pe).transpose(*dims), rtol=1e-9)
        if "_hd" in key or key == "analogue_pair_lowpe":                   # hard disks, the analogue's limit:
            assert not np.isfinite(ds.kn).any()                            # no stiffness
        else:
            assert (ds.kn > 1e3 * ds.P).all()                              # the stiffness rule was applied
    rigid = xr.open_zarr(root / STORE / "sweeps" / "rigid", consolidated=False, chunks=None).load()
    assert list(rigid.phi.values) == list(p.phi_rigid) and list(rigid.system.values) == ["rigid"]
    assert (rigid.mu > 0).all()
    fig4d = xr.open_zarr(root / STORE, group="figures/fig4", consolidated=False, chunks=None).load()
    np.testing.assert_allclose(fig4d.mu_reduced, (fig4d.mu - fig4d.mu_c_subtracted).transpose(*fig4d.mu_reduced.dims))


def test_smoke_brownian_points_at_low_pe_are_hard_disks_at_dt_zero(smoke):
    """fig2's Brownian Pe = 0.3 points come from the three hard-disk runs, taken to dt -> 0; the
    Pe = 3 points and the analogue's are soft contacts (the smoke numbers mean nothing, so only the
    bookkeeping is checked here; the limit itself is test_hard_disk_points_are_taken_to_dt_zero...)."""
    root, _ = smoke
    d = xr.open_zarr(root / STORE, group="figures/fig2", consolidated=False, chunks=None).load()
    b = d.sel(system="brownian")
    for phi in (0.65, 0.73):
        hard, soft = b.sel(phi=phi, Pe=0.3), b.sel(phi=phi, Pe=3.0)
        assert bool(hard.hard_disk) and not bool(soft.hard_disk)
        runs = hard.eta_at_dt.values
        assert np.isfinite(runs).all() and runs.size == len(shared.PARAMS["smoke"].hard_dts)
        assert np.isfinite(float(hard.eta)) and float(hard.eta_err) > 0 and float(hard.eta_sys) >= 0
        assert np.isfinite(float(soft.kn)) and not np.isfinite(float(hard.kn))
    assert not np.nan_to_num(d.hard_disk.sel(system="analogue").values).any()


def test_smoke_zero_shear_and_structure(smoke):
    root, _ = smoke
    f5 = xr.open_zarr(root / STORE, group="figures/fig5", consolidated=False, chunks=None).load()
    assert (f5.P0_reduced > 0).all()
    # smoke runs the unsheared points at their rigid limit (as full mode does): the hard disks keep
    # no overlap beyond the collision step's tolerance (1e-6 d_ij, heyes_melrose)
    assert f5.attrs["zero_shear"].startswith("rigid limit") and "kn_zero" not in f5.attrs
    assert float(f5.P0_max_overlap.sel(system_zero="brownian").max()) <= 1e-6
    f6 = xr.open_zarr(root / STORE, group="figures/fig6", consolidated=False, chunks=None).load()
    g = f6.g.values
    assert np.isfinite(g).all() and (g >= 0).all() and g.sum() > 0
    assert (np.diff(f6.h.values) > 0).all()
    assert (f6.cage_time > 0).all()
    m = f6.msd.sel(system_gaps="brownian").values.ravel()
    m = m[np.isfinite(m)]
    assert m.size > 3 and m[-1] > m[0] > 0                                   # Brownian disks move
    assert sorted(f6.system_sizes.values) == ["analogue_N32", "brownian_N32", "brownian_N48"]
    # smoke runs the Brownian Pe <= 1 points as hard disks, so both sizes run one scan with the
    # same ladder (hard disks against hard disks, soft above Pe = 1), whose two sizes differ in N
    # only, point for point; the analogue its own scan at its rigid limit
    from rheosim.recipes import fig6
    sized = {name for k, sw in fig6.sweeps("smoke").items() if k.startswith("sizes") for name in sw.systems}
    assert sized == {"brownian_N32", "brownian_N48", "analogue_N32"}
    import copy

    from rheosim.scene.sweep import expand
    brownian = [k for k in fig6.sweeps("smoke") if k.startswith("sizes_brownian")]
    assert brownian == [f"sizes_brownian_{shared.HARD_PART}{i}" for i in range(3)] + ["sizes_brownian_highpe"]
    for part in brownian:
        points = list(expand(fig6.sweeps("smoke")[part]))
        small = {(pt.coords["phi"], pt.coords["Pe"]): pt.scene for pt in points if pt.coords["system"] == "brownian_N32"}
        sized = [pt for pt in points if pt.coords["system"] == "brownian_N48"]
        assert sized
        for pt in sized:
            scene = copy.deepcopy(pt.scene)
            scene["system"]["n"] = 32
            assert scene == small[(pt.coords["phi"], pt.coords["Pe"])]


def test_mode_mismatch_and_unknown_names_are_refused(smoke, tmp_path):
    root, _ = smoke
    with pytest.raises(RecipeError, match="another sweep|quick"):
        run_recipe("fig2", root / STORE, "quick")
    with pytest.raises(RecipeError, match="no recipe"):
        run_recipe("fig9", tmp_path / "x.zarr", "smoke")
    with pytest.raises(RecipeError, match="mode"):
        run_recipe("fig2", tmp_path / "x.zarr", "fast")


def test_figures_share_sweeps_in_one_store(smoke):
    """The fixture ran the six recipes into one store: fig 2 ran only its analogue scan after
    fig 1 (the Brownian scans were there), fig 3 nothing (fig 1 ran its sweeps)."""
    root, reports = smoke
    n_analogue = sum(len(sw.axes()["phi"]) * len(sw.axes()["Pe"]) for sw in shared_mod.analogue_pair("smoke").values())
    assert reports["fig2"].ran == n_analogue and reports["fig2"].done_before == reports["fig2"].total - n_analogue
    assert reports["fig3"].ran == 0 and reports["fig3"].done_before == reports["fig3"].total == reports["fig1"].total
    for name in RECIPES:
        assert output_paths(name, root / STORE)[0].exists()               # smoke_<name>.png
        xr.open_zarr(root / STORE, group=f"figures/{name}", consolidated=False)


def test_fig1_reads_another_store_and_overlays_a_csv(smoke, tmp_path):
    root, _ = smoke
    csv_phi = tmp_path / "visc.csv"
    csv_phi.write_text("phi,eta_s,label\n# a comment\n0.40,4.1,mine\n0.50,9.0,mine\n")
    csv_pe = tmp_path / "pe.csv"
    csv_pe.write_text("Pe,eta_s\n0.01,30\n1,8\n")
    rep = run_recipe("fig1", tmp_path / "f1.zarr", "smoke", source=str(root / STORE),
                     csv=[str(csv_phi), str(csv_pe)])
    assert rep.ran == 0 and rep.png.exists()
    d = xr.open_zarr(tmp_path / "f1.zarr", group="figures/fig1", consolidated=False, chunks=None).load()
    assert list(d.csv_axis.values) == ["phi", "phi", "Pe", "Pe"] and list(d.csv_eta_s.values) == [4.1, 9.0, 30, 8]
    np.testing.assert_allclose(d.eta_s, 1.0 + xr.open_zarr(root / STORE, group="figures/fig3",
                                                           consolidated=False).eta.values)
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n")
    with pytest.raises(ValueError, match="header"):
        fig1.read_csv(bad)
    partial = tmp_path / "partial.zarr"                                  # a store without fig 1's Green-Kubo sweep
    shutil.copytree(root / STORE, partial)
    shutil.rmtree(partial / "sweeps" / shared_mod.gk_key(0.73))
    with pytest.raises(RecipeError, match="no sweep"):
        run_recipe("fig1", tmp_path / "f1b.zarr", "smoke", source=str(partial))


def test_cli_list_and_resume(smoke, tmp_path):
    from rheosim.cli.main import app
    from typer.testing import CliRunner

    root, _ = smoke
    runner = CliRunner()
    res = runner.invoke(app, ["recipe", "list"])
    assert res.exit_code == 0, res.output
    for name in RECIPES:
        assert name in res.output
    store = tmp_path / "fig5.zarr"
    shutil.copytree(root / STORE, store)
    res = runner.invoke(app, ["recipe", "fig5", "--smoke", "--out", str(store), "-j", "1", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "0 run now" in res.output and "P0 divergence" in res.output
    assert (tmp_path / "fig5.png").exists() and (tmp_path / "fig5.txt").exists()
    res = runner.invoke(app, ["recipe", "fig5", "--smoke", "--quick", "--out", str(store)])
    assert res.exit_code == 2


class _Inputs:
    """A stand-in for RecipeInputs holding synthetic grids."""

    def __init__(self, grids):
        self.grids = grids

    def keys(self):
        return list(self.grids)

    def grid(self, key):
        return self.grids[key]


def _grid(system, phis, pes, mu, J, rel=0.01, seed=0):
    rng = np.random.default_rng(seed)
    mu = mu * (1 + rel * rng.standard_normal(mu.shape))
    P = np.asarray(pes)[None, :] / J
    tau = mu * P
    eta = tau / np.asarray(pes)[None, :]
    v = {"tau": tau, "P": P, "mu": mu, "J": J, "eta": eta}
    data = {}
    for k, a in v.items():
        data[k] = (("system", "phi", "Pe"), a[None])
        data[f"{k}_err"] = (("system", "phi", "Pe"), np.abs(a[None]) * rel)
    return xr.Dataset(data, coords={"system": [system], "phi": list(phis), "Pe": list(pes)})


def test_fig4_draws_its_points_when_its_fits_fail(smoke, monkeypatch):
    """The smoke runs are too short for any mu_c: panel (a) then draws mu itself, every finite point."""
    root, _ = smoke
    data = xr.open_zarr(root / STORE, group="figures/fig4", consolidated=False, chunks=None).load()
    no_mu_c = [s for s in data.system.values if not np.isfinite(float(data.mu_c_subtracted.sel(system=s)))]
    assert no_mu_c, "the smoke fits were expected to fail"
    shown = {}
    monkeypatch.setattr(fig4.figure_style, "save", lambda fig, png: shown.setdefault("fig", fig))
    fig4.plot(data, root / "unused.png")
    ax = shown["fig"].axes[0]
    drawn = sum(int(np.isfinite(np.asarray(c[0].get_ydata(), float)).sum()) for c in ax.containers)
    d = data.sel(system=no_mu_c)
    finite = int((np.isfinite(d.mu) & (d.mu > 0)).sum())
    assert drawn >= finite > 0, (drawn, finite)
    assert "no μ_c fitted" in " ".join(t.get_text() for t in ax.get_legend().get_texts())


def test_fig4_analysis_recovers_a_herschel_bulkley_law():
    pes = list(np.logspace(-2, 1, 8))
    phis = [0.73, 0.82]
    J = np.array([[pe / (10 + 30 * pe) for pe in pes], [pe / (60 + 200 * pe) for pe in pes]])
    law = lambda j, mc, a: mc + a * np.sqrt(j)  # noqa: E731
    a = np.array([[0.9], [2.5]])                       # a depends on phi, mu_c does not
    grids = {"brownian_pair": _grid("brownian", phis, pes, law(J, 0.04, a), J, seed=1),
             "analogue_pair": _grid("analogue", phis, pes, law(J, 0.04, a), J, seed=2)}
    Jr = np.array([[0.1], [0.03], [0.01], [3e-3], [1e-3]])
    grids["rigid"] = _grid("rigid", [0.68, 0.74, 0.78, 0.80, 0.815], [1.0], law(Jr, 0.09, 0.8), Jr, seed=3)
    # under an imposed P = 1 the label is the nominal J = gamma_dot / P; the recipe uses the bulk
    # shear rate (here 3 % below: wall slip) and the paper's drag at the output phi (0.78 here,
    # the runs' drag being that of phi = 0.80): J = 0.97 Pe (1 - 0.78)/(1 - 0.80)
    jp = np.array([3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1])
    Jeff = 0.97 * jp * 0.22 / 0.20
    gp = _grid("rigid_pressure", [0.80], list(jp), law(Jeff[None, :], 0.09, 0.8), jp[None, :], seed=4)
    gp["shear_rate_bulk"] = (("system", "phi", "Pe"), 0.97 * jp[None, None, :])
    gp["phi_measured"] = (("system", "phi", "Pe"), np.full((1, 1, jp.size), 0.78))
    gp["P"][..., -1] = 1.5  # the last point's gap had not settled: its band P is not the imposed 1
    gp["shear_rate_bulk"][..., -1] *= 1.5
    grids["rigid_pressure"] = gp
    data = fig4.analyse(_Inputs(grids), "smoke")
    d = data.sel(system="rigid_pressure", phi=0.80).sel(Pe=jp)
    assert np.allclose(d.J.values, Jeff)
    assert list(d.hb_point.values) == [True] * 5 + [False] and d.regime.values[-1] == "unsettled"
    for label, mu_c in (("hb shared mu_c, nu free: analogue", 0.04), ("hb shared mu_c, nu free: brownian", 0.04),
                        ("hb nu free: rigid", 0.09), ("hb nu free: rigid_pressure", 0.09)):
        f = get_fit(data, label)
        assert f.ok, f
        assert abs(f.params["mu_c"] - mu_c) < 4 * f.errors["mu_c"] + 0.005, (label, f)
        assert abs(f.params["nu"] - 0.5) < 4 * f.errors["nu"] + 0.05, (label, f)
    assert np.allclose(data.mu_c_phi.sel(system="analogue").dropna("phi"), 0.04, atol=0.01)
    shared = get_fit(data, "hb shared mu_c, nu = 1/2: analogue")
    assert abs(shared.params["a[0.73]"] - 0.9) < 0.05 and abs(shared.params["a[0.82]"] - 2.5) < 0.1
    assert float(data.mu_c_subtracted.sel(system="brownian")) == shared.params["mu_c"]
    assert "mu_c = " in fig4.table(data)


def _plateau_grid():
    """eta_H = 2 (0.84 - phi)^-2 at high Pe, eta_B = eta_H((1 + 0.05)^2 phi) at low Pe, a thinning
    step between (phi = 0.50 ... 0.70, Pe = 1e-3 ... 100); errors 0.2 %. Returns (ds, phis, pes, eta_B)."""
    phis = np.array([0.50, 0.55, 0.60, 0.65, 0.70])
    pes = np.logspace(-3, 2, 11)
    eta_H = 2.0 * (0.84 - phis) ** -2.0
    eta_B = 2.0 * (0.84 - 1.05 ** 2 * phis) ** -2.0
    step = 1.0 / (1.0 + (pes / 0.1) ** 2)            # 1 at low Pe, 0 at high Pe
    eta = eta_H[:, None] + (eta_B - eta_H)[:, None] * step[None, :]
    ds = xr.Dataset({"eta": (("system", "phi", "Pe"), eta[None]), "eta_err": (("system", "phi", "Pe"), 0.002 * eta[None])},
                    coords={"system": ["brownian"], "phi": phis, "Pe": pes})
    ds["mu"] = ds.eta * 0 + 0.1
    ds["mu_err"] = ds.mu * 0.01
    ds["J"] = ds.mu / ds.eta
    return ds, phis, pes, eta_B


def test_plateau_laws_recover_phi_J_and_eps_c():
    """eta_H = 2 (0.84 - phi)^-2 at high Pe, eta_B = eta_H((1 + 0.05)^2 phi) at low Pe, a
    thinning step between: the fits give phi_J, beta and eps_c back."""
    ds, phis, pes, eta_B = _plateau_grid()
    laws, fits = figure_data.plateau_laws(ds)
    free = [f for f in fits if f.label == "eta_H divergence (beta free)"][0]
    assert abs(free.params["phi_J"] - 0.84) < 0.005 and abs(free.params["beta"] - 2.0) < 0.1
    eps = laws.eps_c.values
    assert np.nanmax(np.abs(eps - 0.05)) < 0.005 and np.isfinite(eps).sum() >= 3
    line = [f for f in fits if f.label.startswith("eps_c")][0]
    assert line.ok and abs(line.params["slope"]) < 0.05


def test_plateau_systematic_moves_only_the_amplitude_of_the_divergence():
    """Every point's eta_sys = 2 % of eta (one stiffness rule): eta_H_sys is 2 % of eta_H, and the
    divergence eta_H = A (phi_J - phi)^-beta moved by a common factor 1 +- 0.02 keeps phi_J and
    beta and moves A by 2 % exactly. A grid without eta_sys leaves the fit's systematic unestimated."""
    ds, _, _, _ = _plateau_grid()
    plain_laws, plain = figure_data.plateau_laws(ds)
    assert np.isnan(plain_laws.eta_H_sys).all()
    assert all(f.systematic == {} for f in plain if f.label.startswith("eta_H divergence"))
    ds["eta_sys"] = 0.02 * ds.eta
    laws, fits = figure_data.plateau_laws(ds)
    np.testing.assert_allclose(laws.eta_H_sys.values, 0.02 * laws.eta_H.values, rtol=1e-12)
    for label in ("eta_H divergence (beta = 2)", "eta_H divergence (beta free)"):
        f = [f for f in fits if f.label == label][0]
        assert f.systematic["A"] == pytest.approx(0.02 * f.params["A"], rel=1e-4), label
        assert f.systematic["phi_J"] < 1e-6 and f.systematic["beta"] < 1e-4, (label, f.systematic)


def test_green_kubo_estimate_fills_the_missing_plateau_and_its_stiffness_rule():
    """Fig. 3's second eta_B: the Green-Kubo value where the sheared plateau is NaN, the plateau
    elsewhere, eps_c_gk from Eq. 4 with the Green-Kubo values (exact for eta_B = eta_H((1.05)^2 phi));
    the Pe = 0 runs' k_n = 1e4 P0 at the tabulated phi and log-linear between."""
    ds, phis, pes, eta_B = _plateau_grid()
    laws, fits = figure_data.plateau_laws(ds)
    laws["eta_B"][-1] = np.nan                                   # the plateau out of reach at 0.70
    gk = xr.Dataset({"eta_B_gk": ("phi", eta_B[2:]), "eta_B_gk_err": ("phi", 0.01 * eta_B[2:]),
                     "t_gk": ("phi", np.ones(3))}, coords={"phi": phis[2:]})
    data = fig3.with_green_kubo(laws, gk, fits)
    assert list(data.eta_B_source.values) == ["sheared plateau"] * 4 + ["Green-Kubo"]
    np.testing.assert_allclose(data.eta_B_used.values, np.r_[laws.eta_B.values[:4], eta_B[-1]])
    assert np.isnan(data.eps_c_gk.values[:2]).all()
    # the same inversion as the plateau's eps_c (NaN where (1 + eps_c)^2 phi leaves the fitted range)
    np.testing.assert_allclose(data.eps_c_gk.values[2:4], laws.eps_c.values[2:4], rtol=5e-3, equal_nan=True)
    assert abs(float(data.eps_c_gk.sel(phi=0.60)) - 0.05) < 0.005
    text = fig3.table(data.assign_coords(Pe=pes))
    assert "Green-Kubo eta_B" in text
    # set beside the plateau where both exist (0.60, 0.65), in combined sigma; not where the plateau is NaN
    assert text.count("sigma from the sheared plateau") == 2
    d = data.sel(phi=0.60)
    dev = (float(d.eta_B_gk) - float(d.eta_B)) / math.hypot(float(d.eta_B_gk_err), float(d.eta_B_err))
    assert f"{dev:+.1f} sigma from the sheared plateau" in text
    assert figure_data.deviation_note(12.0, 3.0, 8.0, 4.0, "x") == ", +0.8 sigma from x"  # 4 / 5
    assert figure_data.deviation_note(12.0, 3.0, float("nan"), 4.0, "x") == ""
    p0 = shared_mod.P_ZERO_SHEAR
    assert shared_mod.kn_zero_shear(0.60) == 1e4 * p0[0.60]
    mid = shared_mod.kn_zero_shear(0.70)
    assert mid == pytest.approx(1e4 * (p0[0.67] * p0[0.73]) ** 0.5, rel=0.01)   # geometric mean, 2 digits
    sw = shared_mod.brownian_gk("quick")
    assert sorted(sw) == ["brownian_gk_60", "brownian_gk_67", "brownian_gk_73", "brownian_gk_82"]
    base = sw["brownian_gk_73"].base
    assert base["system"]["Pe"] == 0.0 and base["potentials"][0]["kn"] == 1e4 * p0[0.73]
    assert base["observers"][0]["kind"] == "stress_correlation"
    assert "checkpoint_every" not in base["run"]  # minutes: no checkpoints
    # full mode: about an hour a replica at phi = 0.76 and 0.79, checkpointed (the correlator with
    # them, tests/test_checkpoint.py), so that a point may span working periods
    for key in ("brownian_gk_76", "brownian_gk_79"):
        full = shared_mod.brownian_gk("full")[key].base["run"]
        assert full["checkpoint_every"] < full["steps"] / 2, key


def test_full_mode_green_kubo_points_are_hard_disks_inside_the_bridges_exact_range():
    """Full mode's Green-Kubo points are hard disks (hard_core, heyes_melrose_bridge, no stiffness),
    the correlator sampled at every step (the collisional stress is one step's impulse), the
    pressure every hard_sample_time. Their dt keeps x = D_rel dt (P/(n kT))^2 (D_rel = 2 kT/zeta,
    zeta = 3 pi/(1 - phi); P the soft P0 of shared.P_ZERO_SHEAR raised by 10 % for the rigid limit)
    below 0.03 (largest 0.022, at phi = 0.79), under the x = 0.043 at which the bridge's equation of state at rest was
    measured within 0.06 % of the Monte Carlo (tests/test_validation_zero_shear.py). Each production
    is at least 250 times, and each equilibration at least 10 times, the integral's cut-off t_gk
    measured at N = 400 and dt = 5e-4 (docs/hard_disk_green_kubo.json, log-linear in phi between
    its phi), and the error law measured there, c (t_gk/T)^1/2 with c from the same runs (2.9-4.7),
    expects under 20 % at every phi; phi = 0.82, whose t_gk ~ 240 asks ~1e5 time units, is not run."""
    from rheosim.analysis.equation_of_state import uniform_moments

    p = shared_mod.PARAMS["full"]
    assert p.gk_hard_dt is not None and 0.82 not in p.gk_phi
    rec = json.loads((ROOT / "docs" / "hard_disk_green_kubo.json").read_text())["runs"]
    meas = sorted((r["phi"], r["t_gk"], r["eta_gk_err"] / r["eta_gk"] / math.sqrt(r["t_gk"] / r["time"]))
                  for r in rec.values() if r["n"] == 400 and r["dt"] == 5e-4)
    phis, t_gk, prefactor = [m[0] for m in meas], [math.log(m[1]) for m in meas], [m[2] for m in meas]
    assert 2.5 < min(prefactor) and max(prefactor) < 5
    m2 = uniform_moments()["m2"]
    p0 = shared_mod.P_ZERO_SHEAR
    for phi in p.gk_phi:
        sw = shared_mod.brownian_gk("full")[shared_mod.gk_key(phi)]
        base = sw.base
        assert base["potentials"] == [{"kind": "hard_core"}] and "stiffness" not in base
        assert base["integrator"]["kind"] == "heyes_melrose_bridge" and base["integrator"]["dt"] == p.gk_hard_dt
        assert base["observers"][0] == {"kind": "stress_correlation", "every": 1}
        assert base["observers"][1]["every"] * p.gk_hard_dt == pytest.approx(p.hard_sample_time)
        pz = 1.1 * math.exp(float(np.interp(phi, sorted(p0), [math.log(p0[k]) for k in sorted(p0)])))
        x = 2.0 * (1 - phi) / (3 * math.pi) * p.gk_hard_dt * (pz / (4 * phi / (math.pi * m2))) ** 2
        assert x < 0.03, (phi, x)
        expected_t_gk = math.exp(float(np.interp(phi, phis, t_gk)))
        total = shared_mod.gk_time(p, phi)
        assert total >= 250 * expected_t_gk, (phi, total, expected_t_gk)
        assert shared_mod.gk_equilibration(p, phi) >= 10 * expected_t_gk, (phi, expected_t_gk)
        assert float(np.interp(phi, phis, prefactor)) * math.sqrt(expected_t_gk / total) < 0.2, phi


def test_long_green_kubo_points_run_as_replicas_under_the_point_bound():
    """Full mode: no Green-Kubo point exceeds gk_replica_particle_steps (about 1.3 h at 160 ns
    per hard-disk particle-step, the issue's 2 h a point). phi <= 0.76 run one seed, 0.79 two,
    each equilibrated in full: together their production is gk_time(p, phi), and one replica
    fewer would exceed the bound. The same rule holds for quick mode's soft dt under a made-up
    bound of 5e9; a phi that the run-length table lacks above its least entry is refused."""
    full = shared_mod.PARAMS["full"]
    soft = dataclasses.replace(shared_mod.PARAMS["quick"], gk_replica_particle_steps=5.0e9)
    for mode, p, want in (("full", full, {0.50: 1, 0.60: 1, 0.65: 1, 0.70: 1, 0.73: 1, 0.76: 1, 0.79: 2}),
                          ("quick", soft, {0.60: 1, 0.67: 1, 0.73: 2, 0.82: 5})):
        reps = {}
        for phi in p.gk_phi:
            dt, r = shared_mod.gk_dt(p, phi), shared_mod.gk_replicas(p, phi)
            reps[phi] = r
            steps = int(math.ceil(shared_mod.gk_time(p, phi) / r / dt))
            equilibration = int(math.ceil(shared_mod.gk_equilibration(p, phi) / dt))
            assert p.n * (steps + equilibration) <= p.gk_replica_particle_steps, (mode, phi)
            if r > 1:
                fewer = p.n * (shared_mod.gk_equilibration(p, phi) + shared_mod.gk_time(p, phi) / (r - 1)) / dt
                assert fewer > p.gk_replica_particle_steps, (mode, phi)
            if mode == "full":
                sw = shared_mod.brownian_gk("full")[shared_mod.gk_key(phi)]
                seeds = sw.grid.get("system.seed", [p.seed])
                assert len(seeds) == r and len(set(seeds)) == r and sw.base["system"]["seed"] == p.seed
                run = sw.base["run"]
                assert (run["steps"], run["equilibration_steps"]) == (steps, equilibration)
                assert r * run["steps"] * dt == pytest.approx(shared_mod.gk_time(p, phi), abs=r * dt)
        assert reps == want, mode
    # one replica never: a bound below the equilibration alone is refused
    with pytest.raises(ValueError, match="below the equilibration alone"):
        shared_mod.gk_replicas(dataclasses.replace(full, gk_replica_particle_steps=1e6), 0.79)
    with pytest.raises(ValueError, match="no entry for phi = 0.77"):
        shared_mod.gk_time(full, 0.77)


def test_smoke_green_kubo_replicas_pool_into_one_point(smoke, tmp_path):
    """The smoke mode's Green-Kubo point runs as two replicas (seeds 1, 2; shared.gk_replicas) and
    figure_data.gk_grid pools them into one: two runs counted, G_inf = (A/kT) C(0) the mean of
    theirs (equal runs: C(0) pools as the plain mean of A C(0)), the replicas' own scatter beside
    the pooled error, Fig. 1's Dataset carries the pooled eta_B, and a carry file moves what the
    pooling needs (a point missing a replica's correlator is not pooled)."""
    from rheosim.sweeps.recipe_runner import RecipeInputs

    root, _ = smoke
    key = shared_mod.gk_key(0.73)
    inputs = RecipeInputs({key: root / STORE / "sweeps" / key})
    own = inputs.grid(key).sel(system="brownian").isel(Pe=0)
    assert list(own.seed.values) == [1, 2] and np.isfinite(own.G_inf.values).all()
    gk = figure_data.gk_grid(inputs)
    assert int(gk.gk_replicas.sel(phi=0.73)) == 2
    assert float(gk.G_inf.sel(phi=0.73)) == pytest.approx(float(own.G_inf.mean()), rel=1e-10)
    assert float(gk.eta_B_gk_err.sel(phi=0.73)) > 0
    assert np.isnan(float(gk.eta_B_gk_sys.sel(phi=0.73)))  # the dt systematic: flagged as not estimated
    own_eta = own.eta_gk.values.ravel()
    assert float(gk.eta_gk_scatter.sel(phi=0.73)) == pytest.approx(abs(own_eta[0] - own_eta[1]) / 2, rel=1e-10)
    d1 = xr.open_zarr(root / STORE, group="figures/fig1", consolidated=False, chunks=None).load()
    assert float(d1.eta_s_B_gk.sel(phi=0.73)) == pytest.approx(1 + float(gk.eta_B_gk.sel(phi=0.73)), rel=1e-10)
    # carried to another machine (a carry file keeps each run's variables of <= 512 values, the
    # correlator among them), the replicas pool to the same numbers, bit for bit
    from rheosim.results.store_carry import pack, unpack

    pack(root / STORE / "sweeps" / key, tmp_path / "gk.carry.zip")
    unpack(tmp_path / "gk.carry.zip", tmp_path / "moved.zarr")
    assert figure_data.gk_grid(RecipeInputs({key: tmp_path / "moved.zarr"})).identical(gk)
    # a replica without its correlator (here: a carry that kept only scalars) is not pooled, and
    # with it the point: NaN, and it says how many replicas it could use
    pack(root / STORE / "sweeps" / key, tmp_path / "scalars.carry.zip", max_values=1)
    unpack(tmp_path / "scalars.carry.zip", tmp_path / "scalars.zarr")
    part = figure_data.gk_grid(RecipeInputs({key: tmp_path / "scalars.zarr"})).sel(phi=0.73)
    assert np.isnan(float(part.eta_B_gk)) and int(part.gk_replicas) == 0
    assert "0 of 2 replicas" in str(part.gk_warning.values)


def test_the_figures_mark_which_brownian_points_are_hard_disks(smoke):
    """The smoke store's Brownian points at Pe <= 1 are the hard-disk dt -> 0 limit and those above
    soft contacts: Fig. 1's Dataset says so point by point, Figs. 2, 4 and 5 carry the same flag, and
    the plot marks exactly the flagged points (one dot each, one legend entry per axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rheosim.recipes import figure_style

    root, _ = smoke
    d1 = xr.open_zarr(root / STORE, group="figures/fig1", consolidated=False, chunks=None).load()
    hard = d1.hard_disk.transpose("phi", "Pe").values
    low = np.broadcast_to(d1.Pe.values <= 1, hard.shape)
    measured = np.isfinite(d1.eta_s.transpose("phi", "Pe").values)
    assert hard.dtype == bool and hard[low & measured].all() and not hard[~low].any(), (d1.Pe.values, hard)
    for name in ("fig2", "fig4", "fig5"):
        d = xr.open_zarr(root / STORE, group=f"figures/{name}", consolidated=False, chunks=None).load()
        b = d.hard_disk.sel(system="brownian").transpose("phi", "Pe").values.astype(float)
        has = np.isfinite(b)  # NaN: a (phi, Pe) that this system's sweeps do not hold
        assert has.any() and np.array_equal(b[has] == 1, np.broadcast_to(d.Pe.values <= 1, b.shape)[has]), name
        assert not np.any(d.hard_disk.sel(system="analogue").values == 1), name
    fig, ax = plt.subplots()
    labelled = []
    y = np.array([1.0, 2.0, np.nan, 4.0])
    assert figure_style.mark_hard_disks(ax, [1, 2, 3, 4], y, [1.0, 0.0, 1.0, 1.0], labelled) == 2  # NaN y not drawn
    assert figure_style.mark_hard_disks(ax, [1, 2, 3, 4], y, [1.0, np.nan, 0.0, 0.0], labelled) == 1
    assert figure_style.mark_hard_disks(ax, [1, 2, 3, 4], y, None, labelled) == 0
    assert [h.get_label() for h in ax.get_legend_handles_labels()[0]].count(figure_style.HARD_DISK_LABEL) == 1
    plt.close(fig)


def test_fig4_fits_the_thermal_systems_on_their_shear_thinning_points_only():
    """The paper fits Eq. 3 in the intermediate-Pe regime only (its Fig. 4 caption). A Brownian
    curve whose high-Pe plateau piles up at one J, with mu still creeping up there, off the law:
    those points are not fitted (hb_point False, regime high_pe_plateau), and the fit recovers the
    law of the shear-thinning points (mu_c = 0.04, nu = 1/2); fitted with them it would not."""
    pes = [1e-3, 3e-3, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0]
    phis = [0.73, 0.82]
    thin = np.array(pes[:7])
    j_thin = np.array([thin / (10 + 30 * thin), thin / (60 + 200 * thin)])
    law = lambda j, mc, a: mc + a * np.sqrt(j)  # noqa: E731
    a = np.array([[0.9], [2.5]])
    j_top = j_thin[:, -1:] * np.array([[1.01, 1.02, 1.025, 1.03]])   # J saturates above Pe = 1
    J = np.concatenate([j_thin, j_top], axis=1)
    mu = np.concatenate([law(j_thin, 0.04, a), law(j_top, 0.04, a) * np.array([[1.03, 1.06, 1.09, 1.12]])], axis=1)
    g = _grid("brownian", phis, pes, mu, J, rel=0.002, seed=5)
    # eta flat above Pe = 1 (the high-Pe plateau: tau proportional to Pe there)
    g["eta"][..., 7:] = g["eta"][..., 6:7].values * (1 + 0.001 * np.arange(4))
    g["eta_err"][..., 7:] = 0.002 * g["eta"][..., 7:]
    grids = {"brownian_pair": g, "analogue_pair": _grid("analogue", phis, pes[:7], law(j_thin, 0.04, a), j_thin, seed=6)}
    Jr = np.array([[0.1], [0.03], [0.01], [3e-3], [1e-3]])
    grids["rigid"] = _grid("rigid", [0.68, 0.74, 0.78, 0.80, 0.815], [1.0], law(Jr, 0.09, 0.8), Jr, seed=7)
    data = fig4.analyse(_Inputs(grids), "smoke")
    d = data.sel(system="brownian", phi=phis)
    assert (d.regime.sel(Pe=pes[7:]) == "high_pe_plateau").all(), d.regime.values
    assert not d.hb_point.sel(Pe=pes[7:]).any() and d.hb_point.sel(Pe=pes[1:6]).all()
    f = get_fit(data, "hb shared mu_c, nu free: brownian")
    assert f.ok and abs(f.params["mu_c"] - 0.04) < 4 * f.errors["mu_c"] + 0.005, f
    assert abs(f.params["nu"] - 0.5) < 4 * f.errors["nu"] + 0.03, f
    # the same fit with the plateau points in: off the law by many of its errors
    m = np.isfinite(d.mu.values)
    phi_of = np.broadcast_to(d.phi.values[:, None], d.mu.shape)
    wrong = fig4.hb_shared("with the plateau", d.J.values[m], d.mu.values[m], d.mu_err.values[m],
                           np.array([f"{v:g}" for v in phi_of[m]]))
    assert wrong.reduced_chi2 > 10 * max(f.reduced_chi2, 1.0), (wrong, f)


def test_a_log_panel_with_no_points_yet_is_drawn_empty_not_refused(tmp_path):
    """A figure drawn from the pieces run so far (figure_piece.py figure): a log-log panel whose
    points are all NaN or non-positive becomes a linear panel saying so; a panel with one positive
    point keeps its log axes, and the PNG is written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rheosim.recipes import figure_style

    fig, (empty, full) = plt.subplots(1, 2)
    empty.errorbar([1e-3, 1e-2], [np.nan, -1.0], [0.1, 0.1], marker="s")
    empty.set(xscale="log", yscale="log")
    full.plot([1e-3, 1e-2], [np.nan, 5.0], "o")
    full.scatter([np.nan], [np.nan])
    full.set(xscale="log", yscale="log")
    figure_style.save(fig, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 0
    assert (empty.get_xscale(), empty.get_yscale()) == ("linear", "linear")
    assert [t.get_text() for t in empty.texts] == [figure_style.NO_POINTS]
    assert (full.get_xscale(), full.get_yscale()) == ("log", "log") and not full.texts
