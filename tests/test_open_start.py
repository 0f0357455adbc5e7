"""A scene whose potential is unbounded at contact (entropic_log) starts from its own random
packing with every contact open (rheosim.geometry.start_state): the gaps are at least about
OPEN_MARGIN/2 d_ij, phi is the scene's to rounding, and the run starts (where the packing's 1 %
overlaps used to stop it at step 0 with an infinite force). A scene with bounded forces keeps its
packing as before; a given state with an overlap is still refused."""
from __future__ import annotations

import numpy as np
import pytest

import rheosim
from rheosim.geometry.start_state import OPEN_MARGIN, initial_state
from rheosim.runtime.simulation import SimulationError
from rheosim.scene.specs import parse_scene
from rheosim.validation.fixtures import pair_gaps


def _scene(pots, phi=0.82, n=120, integrator=None):
    return {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": 0.1, "seed": 4}, "potentials": pots,
            "integrator": integrator or {"kind": "adaptive_heun", "dt": 1e-3},
            "observers": [{"kind": "stress", "every": 10}], "run": {"steps": 30, "chunk": 30, "progress": False}}


LOG = [{"kind": "entropic_log", "eps_c": 0.1, "form": "generalized_limit"}]


def test_an_unbounded_potential_starts_with_every_contact_open_at_the_scenes_phi():
    st = initial_state(parse_scene(_scene(LOG)))
    h = pair_gaps(st) / (0.5 * (st.diameters[:, None] + st.diameters[None, :]))[np.triu_indices(st.diameters.size, 1)]
    assert h.min() >= 0.4 * OPEN_MARGIN, h.min()
    assert st.phi == pytest.approx(0.82, rel=1e-12)
    sim = rheosim.Simulation(_scene(LOG), state=st)
    sim.run(steps=30)  # no stop: the forces at the start are finite
    assert np.isfinite(sim.state.positions).all() and len(sim.samples["stress"].values) >= 3


def test_a_bounded_potential_keeps_its_packing_and_a_given_overlap_is_still_refused():
    soft = _scene([{"kind": "harmonic", "kn": 1e4}], integrator={"kind": "euler_maruyama"})
    st = initial_state(parse_scene(soft))
    assert pair_gaps(st).min() < 0  # the plain packing leaves its small overlaps
    with pytest.raises(SimulationError, match="at or inside contact"):
        rheosim.Simulation(_scene(LOG), state=st).run(steps=30)
