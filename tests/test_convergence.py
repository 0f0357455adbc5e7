"""Error against run time: the dt -> 0 reference fit, prefixes, and the converge command."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from rheosim.validation.convergence import _fit_reference, weak_order


def test_joint_fit_recovers_the_reference_and_the_dt_coefficients():
    rng = np.random.default_rng(5)
    dts = np.array([0.02, 0.01, 0.005, 0.0025] * 2)
    kinds = np.array(["euler_maruyama"] * 4 + ["heun"] * 4, dtype=object)
    exact = np.where(kinds == "heun", 5.0 + 400.0 * dts**2, 5.0 + 3.0 * dts)
    err = np.full(dts.size, 2e-4)
    pulls = []
    for _ in range(200):
        q = exact + err * rng.standard_normal(dts.size)
        q0, q0_err, slopes = _fit_reference(dts, kinds, q, err)
        pulls.append((q0 - 5.0) / q0_err)
    (c1, e1, p1), (c1b, e1b, p1b) = slopes["euler_maruyama"]
    (c2, e2, p2), (c2b, e2b, p2b) = slopes["heun"]
    assert (p1, p1b, p2, p2b) == (1, 2, 2, 3)
    assert c1 == pytest.approx(3.0, abs=4 * e1) and c1b == pytest.approx(0.0, abs=4 * e1b)
    assert c2 == pytest.approx(400.0, abs=4 * e2) and c2b == pytest.approx(0.0, abs=4 * e2b)
    # the 1 % dt of Euler-Maruyama from a resolved linear term alone: 0.01 * 5 / 3
    from rheosim.validation.convergence import _dt_for

    assert _dt_for(0.05, [(3.0, 0.01, 1)]) == pytest.approx(0.05 / 3.0, rel=1e-9)
    assert _dt_for(0.05, [(3.0, 0.01, 1), (0.0, 1.0, 2)]) < 0.05 / 3.0  # an unresolved term bounds it
    assert abs(np.mean(pulls)) < 0.3 and 0.8 < np.std(pulls) < 1.25  # honest error of the reference


def test_too_few_points_give_no_reference():
    q0, q0_err, slopes = _fit_reference(np.array([0.1, 0.05]), np.array(["euler_maruyama"] * 2, dtype=object),
                                        np.array([1.0, 1.1]), np.array([0.01, 0.01]))
    assert np.isnan(q0) and slopes == {}


def test_weak_orders_of_the_built_in_integrators():
    assert weak_order("euler_maruyama") == 1 and weak_order("leimkuhler_matthews") == 1 and weak_order("heun") == 2


def test_converge_command_writes_analysis_and_picture(tmp_path):
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    scene = tmp_path / "s.toml"
    # the golden cases' observer kinds in their order (tests/test_golden.py OBS_ALL): its two loops are
    # the golden em_le_harm_noise_all and heun_le_harm_noise
    scene.write_text("""[system]
n = 40
phi = 0.7
kT = 1.0
Pe = 10.0
seed = 2
[[potentials]]
kind = "harmonic"
kn = 10000.0
[noise]
kind = "brownian"
[[observers]]
kind = "stress"
every = 2
[[observers]]
kind = "contacts"
every = 50
[[observers]]
kind = "velocity_profile"
every = 50
[[observers]]
kind = "trajectory"
every = 100000
[run]
strain = 120.0
""")
    out = tmp_path / "c.zarr"
    res = CliRunner().invoke(app, ["converge", str(scene), "--out", str(out), "--integrators",
                                   "euler_maruyama,heun", "--dt-fractions", "0.2,0.1,0.05", "-j", "1",
                                   "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "largest dt_fraction for < 1 % systematic error" in res.output
    an = xr.open_zarr(out, group="analysis", consolidated=False, chunks=None).load()
    assert set(an.integrator.values) == {"euler_maruyama", "heun"}
    assert an.tau_stat.dims[-1] == "fraction"
    # statistical error of a prefix falls with its length, and a shorter prefix costs less time
    st = an.P_stat.isel(system=0).values
    ratio = st[..., 1] / st[..., -1]  # a quarter of the run against all of it: about 2 (measured 1.9)
    assert np.isfinite(ratio).sum() >= 3 and 1.3 < np.nanmean(ratio) < 3.0
    w = an.wall_time_s.isel(system=0).values
    assert np.all(np.diff(w, axis=-1) > 0)
    assert np.isfinite(an.reference.sel(quantity="P")).all()
    assert (tmp_path / "c.png").stat().st_size > 10_000
    # every work-precision axis is labelled, even where it spans less than a decade
    import matplotlib.pyplot as plt

    from rheosim.validation.convergence import figure
    fig = figure(an)
    fig.canvas.draw()
    for ax in fig.axes[len(fig.axes) // 2:]:
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            shown = [t.get_text() for t, v in zip(axis.get_ticklabels(), axis.get_ticklocs())
                     if lo <= v <= hi and t.get_text()]
            assert len(shown) >= 2, (ax.get_ylabel(), lo, hi, shown)
    plt.close(fig)


def test_converge_refuses_bad_input_before_running(tmp_path):
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    runner = CliRunner()

    def said(res) -> str:  # the console wraps long lines
        return " ".join(res.output.split())

    res = runner.invoke(app, ["converge", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "a.zarr")])
    assert res.exit_code == 2 and "no such file" in said(res)
    scene = tmp_path / "s.toml"
    scene.write_text('[system]\nn = 20\nphi = 0.7\nPe = 1.0\n[[potentials]]\nkind = "harmonic"\n[run]\nstrain = 0.1\n')
    res = runner.invoke(app, ["converge", str(scene), "--out", str(tmp_path / "b.zarr"), "--dt-fractions", "0.1,x"])
    assert res.exit_code == 2 and "--dt-fractions" in said(res)
    res = runner.invoke(app, ["converge", str(scene), "--out", str(tmp_path / "c.zarr"), "--integrators", "euler,heun"])
    assert res.exit_code == 2 and "integrator" in said(res)
    assert not any(tmp_path.glob("*.zarr"))  # nothing was written


def test_the_summary_prints_a_bound_as_a_bound():
    """A 1 % dt from an unresolved coefficient (|c| + 2 sigma) is a lower bound and says so."""
    from rheosim.validation.convergence import QUANTITIES, summary

    nq = len(QUANTITIES)
    an = xr.Dataset({
        "reference": (("quantity",), np.ones(nq)), "reference_err": (("quantity",), np.full(nq, 0.01)),
        "dt_fraction_1pct": (("integrator", "quantity"), np.array([[0.0032] * nq, [0.1] * nq])),
        "dt_fraction_1pct_is_bound": (("integrator", "quantity"), np.array([[1] * nq, [0] * nq], dtype=np.int8)),
    }, coords={"integrator": ["euler_maruyama", "heun"], "quantity": list(QUANTITIES)})
    text = summary(an)
    assert "euler_maruyama         largest dt_fraction for < 1 % systematic error: in P at least 0.0032 (a bound" in text, text
    assert "heun                   largest dt_fraction for < 1 % systematic error: in P 0.1; in tau 0.1" in text, text


def test_a_log_axis_with_one_power_of_ten_gets_four_labels():
    """0.051-0.716 spans more than a decade but holds one power of ten (0.1): matplotlib would
    label only that one (the range a CI run of the converge command drew, 2026-12-24)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rheosim.validation.convergence import _label_log_axis
    for lo, hi, labels in ((0.0509, 0.716, 4), (0.2, 0.9, 4), (0.01, 2.0, 3)):
        fig, ax = plt.subplots()
        ax.set_yscale("log")
        ax.set_ylim(lo, hi)
        _label_log_axis(ax.yaxis, lo, hi)
        fig.canvas.draw()
        shown = [t.get_text() for t, v in zip(ax.yaxis.get_ticklabels(), ax.yaxis.get_ticklocs())
                 if lo <= v <= hi and t.get_text()]
        plt.close(fig)
        assert len(shown) == labels, (lo, hi, shown)
