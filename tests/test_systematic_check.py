"""The figures' per-point check of the systematic error against half the statistical one
(recipes/figure_data.with_systematic_check): 0 below half for tau, P and mu, 1 where any is at or
above half (flagged), 2 where any has no estimate; and the table's count per system."""
from __future__ import annotations

import numpy as np
import xarray as xr

from rheosim.recipes import figure_data


def _grid(sys_p, sys_mu):
    pe = [0.01, 0.1, 1.0]
    one = lambda v: (("Pe",), np.asarray(v, float))  # noqa: E731
    return xr.Dataset({"tau": one([1, 2, 3]), "tau_err": one([0.1, 0.1, 0.1]), "tau_sys": one([0.01, 0.01, 0.01]),
                       "P": one([10, 20, 30]), "P_err": one([1.0, 1.0, 1.0]), "P_sys": one(sys_p),
                       "mu": one([0.1, 0.1, 0.1]), "mu_err": one([0.01, 0.01, 0.01]), "mu_sys": one(sys_mu)},
                      coords={"Pe": pe})


def test_each_point_is_below_half_flagged_or_unestimated():
    ds = figure_data.with_systematic_check(_grid([0.49, 0.5, 0.1], [0.001, 0.001, np.nan]))
    assert ds.systematic_check.values.tolist() == [0, 1, 2]  # 0.49 < 0.5 err; 0.5 = half: flagged; NaN
    assert ds.systematic_check.attrs["flag_meanings"].split() == [
        "sys_below_half_err", "sys_at_or_above_half_err", "sys_not_estimated"]
    # the flag is the worst of the three observables: tau's own at half flags every point
    worse = _grid([0.1, 0.1, 0.1], [0.001, 0.001, 0.001]).assign(tau_sys=(("Pe",), [0.05, 0.04, 0.06]))
    assert figure_data.with_systematic_check(worse).systematic_check.values.tolist() == [1, 0, 1]


def test_a_grid_without_systematics_is_not_estimated_and_the_table_counts():
    ds = _grid([0.1, 0.1, 0.1], [0.001, 0.001, 0.001]).drop_vars(["P_sys"])
    ds = figure_data.with_systematic_check(ds)
    assert ds.systematic_check.values.tolist() == [2, 2, 2]
    both = xr.concat([figure_data.with_systematic_check(_grid([0.49, 0.5, 0.1], [0.001, 0.001, np.nan])), ds],
                     dim=xr.Variable("system", ["a", "b"]))
    lines = figure_data.systematic_lines(both)
    assert lines[1] == "  a: 1 below half, 1 at or above half (flagged), 1 not estimated, of 3 points"
    assert lines[2] == "  b: 0 below half, 0 at or above half (flagged), 3 not estimated, of 3 points"
