"""`rheosim export`: the trajectory as GSD (HOOMD schema) and extended XYZ, read back.

The Lees-Edwards shear is HOOMD's tilt xy = offset/Ly: under HOOMD's tilted-box minimum image
(lattice vectors (Lx, 0), (xy Ly, Ly); written out here from HOOMD's documented convention) every
pair separation equals rheosim's Lees-Edwards minimum image, and a disk's image across the top
boundary is the same point in both.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from rheosim.results.export import Frames, frames_of, write_gsd, write_xyz
from rheosim.results.io import open_results
from rheosim.plugins.boundaries.lees_edwards import le_minimum_image, le_wrap

gsd_hoomd = pytest.importorskip("gsd.hoomd")

SCENE = """
[system]
n = 16
phi = 0.7
kT = 1.0
Pe = 0.05
seed = 4
[[potentials]]
kind = "harmonic"
kn = 1e3
[[observers]]
kind = "trajectory"
every = 50
[run]
steps = 300
equilibration_steps = 0
"""


def hoomd_min_image(d: np.ndarray, box) -> np.ndarray:
    """HOOMD's minimum image of separations d (..., 2) in the box [Lx, Ly, Lz, xy, xz, yz] (2D):
    a shift by one Ly in y carries xy Ly in x, then x is wrapped by Lx."""
    Lx, Ly, xy = box[0], box[1], box[3]
    d = d.copy()
    img = np.rint(d[..., 1] / Ly)
    d[..., 1] -= img * Ly
    d[..., 0] -= img * Ly * xy
    d[..., 0] -= Lx * np.rint(d[..., 0] / Lx)
    return d


def _synthetic(offsets, Lx=7.0, Ly=5.0, n=40, seed=3) -> Frames:
    rng = np.random.default_rng(seed)
    f = len(offsets)
    pos = np.stack([rng.uniform(-Lx / 2, Lx / 2, (f, n)), rng.uniform(-Ly / 2, Ly / 2, (f, n))], axis=-1)
    pos[:, 0] = (-0.1, Ly / 2 - 0.05)  # a disk just below the top boundary
    offsets = np.asarray(offsets, float)
    return Frames(positions=pos, diameters=rng.uniform(0.5, 1.5, n), steps=np.arange(f) * 100 + 7,
                  time=np.arange(f) * 0.5, strain=offsets / Ly, offset=offsets, Lx=Lx, Ly=Ly, periodic_y=True)


def test_tilt_reproduces_the_lees_edwards_image(tmp_path):
    Lx, Ly = 7.0, 5.0
    frames = _synthetic([0.0, 1.3, -2.9, 3.49, -3.5], Lx, Ly)
    path = tmp_path / "t.gsd"
    write_gsd(frames, path)
    with gsd_hoomd.open(str(path)) as traj:
        assert len(traj) == 5
        for k, fr in enumerate(traj):
            box = np.asarray(fr.configuration.box, float)
            off = frames.offset[k]
            assert box[[0, 1, 2, 4, 5]] == pytest.approx([Lx, Ly, 1, 0, 0])
            assert box[3] == pytest.approx(off / Ly, rel=1e-6, abs=1e-7)
            assert fr.configuration.dimensions == 2 and fr.configuration.step == frames.steps[k]
            r = np.asarray(fr.particles.position, float)
            assert np.all(r[:, 2] == 0)
            # inside HOOMD's tilted cell: -Lx/2 <= x - xy y < Lx/2 (float32 rounding allowed)
            s = r[:, 0] - box[3] * r[:, 1]
            assert np.all(s >= -Lx / 2 - 1e-5) and np.all(s < Lx / 2 + 1e-5)
            # every pair: HOOMD's tilted minimum image == rheosim's Lees-Edwards minimum image
            d_gsd = hoomd_min_image(r[:, None, :2] - r[None, :, :2], box)
            p = frames.positions[k]
            d_le = np.array([[le_minimum_image(p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], Lx, Ly, off)
                              for j in range(len(p))] for i in range(len(p))])
            np.testing.assert_allclose(d_gsd, d_le, atol=2e-5)
            # the top disk's image across the top boundary: rheosim's (x + offset, y + Ly) and
            # HOOMD's r + a2 = r + (xy Ly, Ly) are the same point (x is periodic in Lx)
            x0, y0 = p[0]
            img_le = np.array([x0 + off, y0 + Ly])
            img_h = r[0, :2] + np.array([box[3] * Ly, Ly])
            shift = (img_h[0] - img_le[0]) / Lx
            assert img_h[1] == pytest.approx(img_le[1], abs=1e-5) and abs(shift - round(shift)) < 1e-5
            np.testing.assert_allclose(le_wrap(*img_le, Lx, Ly, off), [x0, y0], atol=1e-12)


def test_walls_frames_are_untilted_and_the_box_covers_the_walls(tmp_path):
    fr = _synthetic([0.0, 0.0])
    fr.periodic_y, fr.wall_layer = False, 1.5
    write_gsd(fr, tmp_path / "w.gsd")
    reach = 2 * np.abs(fr.positions[..., 1]).max() + fr.diameters.max()
    with gsd_hoomd.open(str(tmp_path / "w.gsd")) as traj:
        box = traj[1].configuration.box
        assert box[3] == 0
        assert box[1] == pytest.approx(max(fr.Ly, reach) + 3.0)
        assert np.allclose(traj[1].particles.position[:, :2], fr.positions[1], atol=1e-6)


def test_xyz_lattice_holds_the_tilt(tmp_path):
    frames = _synthetic([1.3, -2.9])
    write_xyz(frames, tmp_path / "t.xyz")
    lines = (tmp_path / "t.xyz").read_text().splitlines()
    n = frames.positions.shape[1]
    assert int(lines[0]) == n and len(lines) == 2 * (n + 2)
    for k in range(2):
        head = lines[k * (n + 2) + 1]
        lattice = [float(v) for v in head.split('Lattice="')[1].split('"')[0].split()]
        assert lattice == pytest.approx([7, 0, 0, frames.offset[k], 5, 0, 0, 0, 1])
        assert f"Step={frames.steps[k]}" in head and 'pbc="T T F"' in head
        rows = [ln.split() for ln in lines[k * (n + 2) + 2:(k + 1) * (n + 2)]]
        assert {r[0] for r in rows} == {"mobile"}
        xyz = np.array([[float(v) for v in r[1:4]] for r in rows])
        radius = np.array([float(r[4]) for r in rows])
        np.testing.assert_allclose(radius, frames.diameters / 2, rtol=1e-9)
        # cell corner at the origin: fractional coordinates in [0, 1)
        frac = np.linalg.solve(np.array(lattice).reshape(3, 3).T, xyz.T).T
        assert np.all(frac >= -1e-9) and np.all(frac < 1 + 1e-9)
        # the same points as rheosim's, modulo the lattice
        back = xyz - np.array([0.5 * (7 + frames.offset[k]), 2.5, 0.5])
        d = hoomd_min_image(back[:, None, :2] - frames.positions[k][None, :, :2], [7, 5, 1, frames.offset[k] / 5])
        assert np.abs(np.diagonal(d, axis1=0, axis2=1)).max() < 1e-8


@pytest.fixture(scope="module")
def run_store(tmp_path_factory):
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    tmp = tmp_path_factory.mktemp("export")
    (tmp / "s.toml").write_text(SCENE)
    res = CliRunner().invoke(app, ["run", str(tmp / "s.toml"), "-o", str(tmp / "run.zarr"), "--no-progress"])
    assert res.exit_code == 0, res.output
    return tmp / "run.zarr"


def test_cli_export_of_a_run_reads_back(run_store, tmp_path):
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    out = tmp_path / "traj.gsd"
    res = CliRunner().invoke(app, ["export", str(run_store), "-o", str(out)])
    assert res.exit_code == 0, res.output
    ds = open_results(run_store)
    pos = ds.positions.values[0, 0]
    steps = np.rint(ds.frame_time.values / ds.attrs["dt"]).astype(int)
    assert len(steps) == 6 and list(steps) == [0, 50, 100, 150, 200, 250]
    with gsd_hoomd.open(str(out)) as traj:
        assert len(traj) == len(steps)
        for k, fr in enumerate(traj):
            assert fr.configuration.step == steps[k]
            assert fr.particles.N == 16 and list(fr.particles.types) == ["mobile", "wall"]
            assert np.all(fr.particles.typeid == 0)
            np.testing.assert_allclose(fr.particles.diameter, ds.diameters.values[0, 0], rtol=1e-6)
            box = fr.configuration.box
            assert box[3] == pytest.approx(ds.frame_offset.values[k] / ds.attrs["Ly"], abs=1e-7)
            d = hoomd_min_image(np.asarray(fr.particles.position, float)[:, :2] - pos[k], box)
            assert np.abs(d).max() < 1e-5  # the same points as the store's
            assert fr.log["rheosim/strain"][0] == pytest.approx(ds.frame_strain.values[k])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["traj.gsd"]  # no temporary left
    res = CliRunner().invoke(app, ["export", str(run_store), "-o", str(out)])
    assert res.exit_code == 2 and "--overwrite" in res.output
    res = CliRunner().invoke(app, ["export", str(run_store), "-o", str(out), "--overwrite", "-f", "xyz"])
    assert res.exit_code == 0 and out.read_text().startswith("16\nLattice=")


def test_export_a_sweep_point_by_name_or_path(tmp_path):
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    sweep = tmp_path / "sw.toml"
    base = SCENE.replace("[system]", "[base.system]").replace("[[potentials]]", "[[base.potentials]]") \
        .replace("[[observers]]", "[[base.observers]]").replace("[run]", "[base.run]")
    sweep.write_text('name = "exp"\n' + base + '\n[grid]\n"system.seed" = [4, 5]\n')
    store = tmp_path / "sw.zarr"
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(sweep), "-o", str(store), "-j", "1", "--no-progress"])
    assert res.exit_code == 0, res.output
    keys = sorted(p.name for p in (store / "runs").iterdir() if not p.name.startswith(".") and p.is_dir())
    assert len(keys) == 2
    res = runner.invoke(app, ["export", str(store), "-o", str(tmp_path / "a.gsd")])
    assert res.exit_code == 2 and "--point" in res.output and keys[0] in res.output
    res = runner.invoke(app, ["export", str(store), "--point", keys[1], "-o", str(tmp_path / "a.gsd")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["export", str(store / "runs" / keys[1]), "-o", str(tmp_path / "b.gsd")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "a.gsd").read_bytes() == (tmp_path / "b.gsd").read_bytes()
    res = runner.invoke(app, ["export", str(store / "runs" / keys[0]), "-o", str(tmp_path / "c.gsd")])
    with gsd_hoomd.open(str(tmp_path / "a.gsd")) as a, gsd_hoomd.open(str(tmp_path / "c.gsd")) as c:
        assert not np.allclose(a[0].particles.position, c[0].particles.position)  # two seeds, two packings
    res = runner.invoke(app, ["export", str(store), "--point", "nosuch", "-o", str(tmp_path / "d.gsd")])
    assert res.exit_code == 2 and "nosuch" in res.output and not (tmp_path / "d.gsd").exists()


def test_a_run_without_trajectory_is_refused(tmp_path):
    import xarray as xr
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    store = tmp_path / "r.zarr"
    xr.Dataset({"tau": ("phi", [1.0])}, attrs={"spec": json.dumps({"boundary": {"kind": "lees_edwards"}})}
               ).to_zarr(store, consolidated=False)
    res = CliRunner().invoke(app, ["export", str(store), "-o", str(tmp_path / "t.gsd")])
    assert res.exit_code == 2 and "has no trajectory" in res.output and "trajectory" in res.output
    assert not (tmp_path / "t.gsd").exists()
    with pytest.raises(Exception, match="no trajectory"):
        frames_of(open_results(store), str(store))
