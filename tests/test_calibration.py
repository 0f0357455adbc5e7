"""The stiffness rule k_n = (k_n/P) P: calibration runs measure P at the state point and set k_n."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rheosim import Simulation
from rheosim.core.statistics import mean_with_error
from rheosim.runtime.calibration import calibrated_scene
from rheosim.scene.specs import SpecError, parse_scene
from rheosim.scene.sweep import parse_sweep
from rheosim.sweeps.runner import run_sweep

SCENE = {"system": {"n": 100, "phi": 0.8, "kT": 0.0, "shear_rate": 0.01, "seed": 2},
         "potentials": [{"kind": "harmonic", "kn": 100.0}], "observers": [{"kind": "stress", "every": 20}],
         "run": {"strain": 2.0, "equilibration_strain": 0.3},
         "stiffness": {"kn_over_P": 1e4, "tolerance": 0.1, "strain": 0.5, "equilibration_strain": 0.3}}


def test_calibration_reaches_the_target_ratio_on_a_real_scene():
    spec, rec = calibrated_scene(parse_scene(SCENE))
    assert rec["calibration_converged"] == 1 and rec["calibration_iterations"] >= 2
    kn = spec.potentials[0].kn
    assert kn == pytest.approx(rec["kn_calibrated"]) and spec.stiffness is None
    hist = json.loads(rec["calibration_history"])
    assert hist[0]["kn"] == 100.0 and abs(hist[-1]["kn_next"] - hist[-1]["kn"]) / hist[-1]["kn"] < 0.1
    # dt follows the stiffness through dt_fraction
    sim = Simulation(spec)
    assert sim.dt == pytest.approx(0.05 * sim.zeta / kn)
    # an independent production run (another packing seed, longer) at the calibrated k_n
    prod = parse_scene({**spec.model_dump(), "system": {**spec.system.model_dump(), "seed": 7}})
    sim = Simulation(prod).run_scene()
    est = mean_with_error(sim.samples["stress"].values[:, 2])
    ratio = kn / est.mean
    rel_err = est.stderr / est.mean
    assert abs(ratio / 1e4 - 1) < 0.1 + 3 * rel_err, (ratio, rel_err)
    # soft contacts (the start, k_n = 100) give a visibly lower pressure: the rule matters
    assert hist[0]["P"] < 0.7 * est.mean


def test_calibration_that_does_not_settle_says_so():
    d = {**SCENE, "stiffness": {**SCENE["stiffness"], "max_iterations": 1}}
    spec, rec = calibrated_scene(parse_scene(d))
    assert rec["calibration_converged"] == 0 and "did not settle" in rec["calibration_warning"]
    assert "max_iterations" in rec["calibration_warning"]


@pytest.mark.parametrize("change, field", [
    ({"integrator": {"kind": "euler_maruyama", "dt": 1e-4}}, "stiffness"),
    ({"stiffness": {"kn_over_P": 0.5}}, "stiffness.kn_over_P"),
    ({"system": {"n": 100, "phi": 0.8, "kT": 0.0, "shear_rate": 0.0}, "run": {"steps": 10}}, "stiffness"),
])
def test_bad_stiffness_rule_is_refused(change, field):
    with pytest.raises(SpecError, match=field.replace(".", r"\.")):
        parse_scene({**SCENE, **change})


def test_sweep_points_record_the_calibrated_stiffness(tmp_path):
    base = {**SCENE, "system": {**SCENE["system"], "n": 40}, "run": {"strain": 0.3},
            "stiffness": {**SCENE["stiffness"], "strain": 0.3, "equilibration_strain": 0.1, "tolerance": 0.3}}
    sw = parse_sweep({"base": base, "grid": {"system.shear_rate": [0.01, 0.02]}})
    out = tmp_path / "cal.zarr"
    assert run_sweep(sw, out, workers=1).ran == 2
    from rheosim.results.store import SweepStore

    st = SweepStore.open(out)
    ds = st.dataset().load()
    for p in st.points:
        run = st.run_dataset(p.key)
        assert float(ds.kn.values[p.index]) == pytest.approx(run.attrs["kn_calibrated"])
        assert run.attrs["kn_calibrated"] == pytest.approx(1e4 * run.attrs["calibration_P"])
        assert json.loads(run.attrs["spec"])["potentials"][0]["kn"] == pytest.approx(run.attrs["kn_calibrated"])
    assert np.all(ds.kn.values > 1000)


def test_the_calibration_comes_before_the_simulation_is_built():
    """Simulation(spec) refuses a rule not yet applied (naming the way to apply it); calibrated_simulation
    runs the calibration, builds the run at the calibrated k_n and keeps the scene as given."""
    import rheosim
    from rheosim.scene.specs import SpecError, scene_json

    given = parse_scene({**SCENE, "stiffness": {**SCENE["stiffness"], "max_iterations": 1}})
    with pytest.raises(SpecError, match="calibrated_simulation"):
        Simulation(given)
    sim = rheosim.calibrated_simulation(given)
    rec = sim.calibration
    assert rec["calibration_iterations"] == 1 and sim.spec.potentials[0].kn == rec["kn_calibrated"]
    assert sim.scene_json == scene_json(given) and sim.stiffness_rule == given.stiffness
    assert sim.dt == pytest.approx(0.05 * sim.zeta / rec["kn_calibrated"])
