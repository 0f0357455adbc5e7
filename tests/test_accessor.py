"""ds.rheo: the done mask, the fits of rheosim fit and error-bar plots, on a real store and exact data."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402

import rheosim  # noqa: E402,F401  (registers ds.rheo)
from rheosim.analysis.sweep_fits import fit_dataset  # noqa: E402
from rheosim.results.store import SweepStore  # noqa: E402
from rheosim.scene.sweep import parse_sweep  # noqa: E402
from rheosim.sweeps.runner import run_sweep  # noqa: E402

PHI = np.array([0.70, 0.74, 0.78, 0.80])
PE = np.logspace(-3, 3, 13)
MU_C, A_HB, NU = 0.1, 0.5, 0.4
A_DIV, PHI_J, BETA = 2.0, 0.84, 2.0


def exact(status: bool = True) -> xr.Dataset:
    """A sweep-store-like Dataset on (system, phi, Pe) with exact laws and 1 % errors: mu(J)
    Herschel-Bulkley; eta = eta_H(phi) (1 + 9 c(Pe)), c = 1 below Pe = 0.01, 0 above Pe = 10,
    linear in log Pe between: a low-Pe plateau, shear thinning and an exact high-Pe plateau."""
    J = np.broadcast_to(np.logspace(-4, -1, PE.size), (PHI.size, PE.size)) * (1 + np.arange(PHI.size))[:, None]
    mu = MU_C + A_HB * J ** NU
    eta_H = A_DIV * (PHI_J - PHI) ** -BETA
    c = np.clip((1 - np.log10(PE)) / 3, 0, 1)
    eta = eta_H[:, None] * (1 + 9 * c[None, :])
    P = mu / (J * eta)  # any P: tau = mu P, and J = mu/eta holds by construction
    dims = ("system", "phi", "Pe")
    data = {name: (dims, v[None], {"units": "1"}) for name, v in
            (("mu", mu), ("mu_err", 0.01 * mu), ("J", J), ("eta", eta), ("eta_err", 0.01 * eta),
             ("tau", mu * P), ("P", P))}
    if status:
        data["status"] = (dims, np.ones((1, PHI.size, PE.size), np.int8))
    return xr.Dataset(data, coords={"system": ["analogue"], "phi": PHI, "Pe": PE})


def test_fit_hb_recovers_the_exact_law_and_agrees_with_rheosim_fit():
    ds = exact()
    free = ds.rheo.fit_hb()
    for name, want in (("mu_c", MU_C), ("a", A_HB), ("nu", NU)):
        assert free.params[name] == pytest.approx(want, rel=1e-6), name
    fixed = ds.rheo.fit_hb(system="analogue", nu=0.4)
    assert fixed.params["nu"] == 0.4 and fixed.errors["nu"] == 0.0
    assert fixed.params["mu_c"] == pytest.approx(MU_C, rel=1e-9) and fixed.params["a"] == pytest.approx(A_HB, rel=1e-9)
    fits = fit_dataset(ds)  # what `rheosim fit` stores
    hb = fits.value.sel(system="analogue", fit="hb")
    for name in ("mu_c", "a", "nu"):
        assert free.params[name] == pytest.approx(float(hb.sel(parameter=name)), rel=1e-12)


def test_divergence_recovers_the_exact_high_pe_plateau_law():
    res = exact().rheo.divergence()
    assert res.params["A"] == pytest.approx(A_DIV, rel=1e-6)
    assert res.params["phi_J"] == pytest.approx(PHI_J, rel=1e-6)
    assert res.params["beta"] == pytest.approx(BETA, rel=1e-6)
    fixed = exact().rheo.divergence(beta=2.0)
    assert fixed.params["beta"] == 2.0 and fixed.params["phi_J"] == pytest.approx(PHI_J, rel=1e-9)


def test_failed_points_are_left_out_of_the_fits():
    ds = exact()
    ds["status"][0, 1, 6] = 2  # a failed point whose stored numbers are garbage
    ds["mu"][0, 1, 6] = 50.0
    assert int(ds.rheo.done.sum()) == PHI.size * PE.size - 1
    assert ds.rheo.fit_hb().params["mu_c"] == pytest.approx(MU_C, rel=1e-6)
    figure = exact(status=False)  # a recipe's figure Dataset: no status, NaN where missing
    figure["eta"][0, 0, 0] = np.nan
    assert not bool(figure.rheo.done[0, 0, 0]) and int(figure.rheo.done.sum()) == PHI.size * PE.size - 1


def test_refusals_say_what_to_select():
    two = xr.concat([exact(), exact().assign_coords(system=["rigid"])], dim="system")
    with pytest.raises(ValueError, match=r"give system=, one of \['analogue', 'rigid'\]"):
        two.rheo.fit_hb()
    with pytest.raises(ValueError, match=r"no system 'brownian'"):
        two.rheo.divergence(system="brownian")
    with pytest.raises(ValueError, match=r"needs dimensions phi and Pe"):
        exact().isel(phi=0).rheo.fit_hb()
    with pytest.raises(ValueError, match=r"no variable or coordinate 'viscosity'"):
        exact().rheo.plot("viscosity")


@pytest.fixture(scope="module")
def real_store(tmp_path_factory):
    """A real 2 x 2 sweep (N = 40, strain 0.1): at max_overlap = 1e-5 the dense points fail."""
    out = tmp_path_factory.mktemp("rheo") / "s.zarr"
    sweep = parse_sweep({
        "name": "accessor", "base": {
            "system": {"n": 40, "phi": 0.8, "kT": 1.0, "Pe": 0.1, "seed": 3},
            "potentials": [{"kind": "harmonic", "kn": 1000.0}],
            "observers": [{"kind": "stress", "every": 10}],
            "run": {"strain": 0.1, "chunk": 500}},
        "grid": {"system.Pe": [0.1, 1.0], "run.max_overlap": [0.3, 1e-5]}})
    run_sweep(sweep, out, workers=1)
    return out


def test_on_a_real_store_done_follows_the_point_statuses(real_store):
    ds = xr.open_zarr(real_store, consolidated=False, chunks=None).load()
    st = SweepStore.open(real_store)
    want = np.zeros(ds.status.shape, bool)
    for p in st.points:
        want[p.index] = st.point_status(p.key).state == "done"
    assert want.sum() == 2 and (ds.rheo.done.values == want).all()
    assert ds.Pe.attrs == {"long_name": "Peclet number eta_f gammadot d^3/kT", "units": "1"}
    assert ds.max_overlap.attrs["units"] == "1" and "run.max_overlap" in ds.max_overlap.attrs["long_name"]


def test_plot_draws_the_done_points_with_their_error_bars(real_store):
    ds = xr.open_zarr(real_store, consolidated=False, chunks=None).load()
    ax = ds.rheo.plot("eta", x="Pe")
    bars = ax.containers  # one errorbar container per line: (data line, caps, bars)
    assert [c.get_label() for c in bars] == ["max_overlap=0.3", "max_overlap=1e-05"]
    assert ax.get_title() == "system=rigid"
    np.testing.assert_array_equal(bars[0].lines[0].get_ydata(), ds.eta.isel(system=0, max_overlap=0).values)
    assert np.isfinite(bars[0].lines[0].get_ydata()).all()
    assert np.isnan(bars[1].lines[0].get_ydata()).all()  # the failed points are not drawn
    assert ax.get_xlabel() == "Pe: Peclet number eta_f gammadot d^3/kT [1]" and ax.get_xscale() == "linear"
    assert ax.get_ylabel().startswith("eta: particle-borne viscosity")
    segments = bars[0].lines[2][0].get_segments()  # the error bars of the first line: y -+ err
    np.testing.assert_allclose([s[1, 1] - s[0, 1] for s in segments], 2 * ds.eta_err.isel(system=0, max_overlap=0).values)


def test_plot_mu_against_j_in_log_scale():
    ax = exact().rheo.plot("mu", x="J")
    assert len(ax.containers) == PHI.size and ax.get_xscale() == "log" and ax.get_yscale() == "linear"
    np.testing.assert_allclose(ax.containers[2].lines[0].get_xdata(), exact().J.values[0, 2])
    np.testing.assert_allclose(ax.containers[2].lines[0].get_ydata(), exact().mu.values[0, 2])
