"""Per-disk observer state built from pairs (issue 21 item 4): a pair fragment may accumulate
into its own parameter array ({p}[i]), which the pair pass now receives. A contacts-per-disk
histogram written as a plugin observer has, sample by sample, the mean the built-in contacts
observer reports as z; loops that permute the disks refuse it, naming why."""
from __future__ import annotations

import numpy as np
import pytest

import rheosim
from rheosim.scene.specs import SpecError

TOY = '''
from typing import Literal

import numpy as np
from pydantic import Field

from rheosim.core.components import Observer
from rheosim.core.registry import register


@register
class ToyContactHistogram(Observer):
    """Histogram of the contacts (r < d_ij) of each mobile disk: per sample, the number of disks
    with 0, 1, ..., bins - 1 contacts (the last bin holds bins - 1 or more)."""

    kind: Literal["toy_contact_histogram"] = "toy_contact_histogram"
    bins: int = Field(10, ge=2, le=64)
    pair_code = """
if r < dij:
    {p}[1 + i] += 1.0
    {p}[1 + j] += 1.0
"""
    finish_code = """
for q in range(n_mobile):
    c = int({p}[1 + q])
    if c >= {p}[0]:
        c = int({p}[0]) - 1
    {buf}[{row}, c] += 1.0
for q in range(1, {p}.shape[0]):
    {p}[q] = 0.0
"""

    def parameters(self, ctx):
        # an array (not a tuple): the same array reaches every chunk, so the fragments may write it
        out = np.zeros(1 + ctx.n_mobile + 256)  # room for wall disks
        out[0] = self.bins
        return out

    def values(self, ctx):
        return [f"n_{b}" for b in range(self.bins)]
'''


@pytest.fixture(scope="module")
def toy(tmp_path_factory, toy_plugin_module):
    with toy_plugin_module(tmp_path_factory.mktemp("toy_pair_state"), "toy_rheosim_pair_state", TOY, [("observer", "toy_contact_histogram")]) as module:
        yield module


def _scene(**run):
    return {"system": {"n": 120, "phi": 0.8, "kT": 1.0, "Pe": 1.0, "seed": 2},
            "potentials": [{"kind": "harmonic", "kn": 1e3}], "noise": {"kind": "brownian"},
            "observers": [{"kind": "toy_contact_histogram", "every": 7, "bins": 12},
                          {"kind": "contacts", "every": 7}],
            "run": {"steps": 3000, "chunk": 1000, **run}}


def test_histogram_mean_is_the_contacts_observers_z(toy):
    sim = rheosim.Simulation(_scene())
    sim.run(steps=3000)
    hist = sim.samples["toy_contact_histogram"].values
    z = sim.samples["contacts"].values[:, 0]
    assert hist.shape[0] == z.shape[0] > 400
    assert np.all(hist.sum(axis=1) == 120)  # every disk counted once per sample
    assert hist[:, -1].sum() == 0  # no disk with 11 or more contacts
    mean = (hist * np.arange(hist.shape[1])).sum(axis=1) / 120
    np.testing.assert_allclose(mean, z, rtol=0, atol=1e-12)  # sample by sample, not just on average
    assert z.mean() > 1.0  # a dense packing: the check is not on empty histograms


def test_loops_that_permute_the_disks_refuse_it(toy):
    with pytest.raises(SpecError, match="toy_contact_histogram.*per-disk state.*sort"):
        rheosim.Simulation(_scene(sort="cell"))
    with pytest.raises(SpecError, match="toy_contact_histogram.*per-disk state"):
        rheosim.Simulation(_scene(loop="parallel"))
    assert rheosim.Simulation(_scene(sort="auto")).sort == "none"
    # the CUDA kernels do not pass observers their parameter arrays: refused before anything runs
    with pytest.raises(SpecError, match="toy_contact_histogram.*per-disk state.*CUDA backend"):
        rheosim.Simulation(_scene(backend="cuda"))
