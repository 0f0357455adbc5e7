"""Every CLI verb answers a bad input or output path with exit 2 and a message naming it, no
traceback, nothing written and every input byte-identical afterwards. All the cases here are
refused before anything runs, so they cost no simulation."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from rheosim.cli.main import app

SCENE = """[system]
n = 16
phi = 0.7
kT = 1.0
Pe = 0.05
seed = 4
[[potentials]]
kind = "harmonic"
kn = 1e3
[run]
strain = 0.01
"""
SWEEP = """name = "tiny"
[base]
system = { n = 16, phi = 0.7, kT = 1.0, Pe = 0.05, seed = 4 }
potentials = [ { kind = "harmonic", kn = 1000.0 } ]
run = { strain = 0.01 }
[grid]
"system.seed" = [4, 5]
"""


def _run_store(path: Path, trajectory: bool = True) -> Path:
    """A small store shaped like `rheosim run`'s (no simulation): 3 frames of 4 disks."""
    data, coords = {"tau": (("phi", "Pe"), [[1.0]])}, {}
    if trajectory:
        rng = np.random.default_rng(1)
        data["positions"] = (("phi", "Pe", "frame", "disk", "xy"), rng.uniform(-1.5, 1.5, (1, 1, 3, 4, 2)))
        data["diameters"] = (("phi", "Pe", "disk"), np.ones((1, 1, 4)))
        coords = {"frame_time": ("frame", [0.0, 0.1, 0.2]), "frame_strain": ("frame", [0.0, 0.1, 0.2]),
                  "frame_offset": ("frame", [0.0, 0.3, 0.6])}
    attrs = {"spec": json.dumps({"boundary": {"kind": "lees_edwards"}}), "dt": 0.01, "Lx": 3.0, "Ly": 3.0}
    xr.Dataset(data, coords=coords, attrs=attrs).to_zarr(path, consolidated=False)
    return path


@pytest.fixture
def ws(tmp_path, monkeypatch):
    """A working folder with one of each kind of path; the tests run in it."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scene.toml").write_text(SCENE)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    (tmp_path / "binary.toml").write_bytes(b"\x7fELF\x02\x01\x01\x00\xff\xfe" * 20)
    (tmp_path / "empty.toml").write_bytes(b"")
    (tmp_path / "afolder").mkdir()
    (tmp_path / "afolder" / "keep.txt").write_text("keep me\n")
    (tmp_path / "afile.txt").write_text("precious\n")
    (tmp_path / "data.csv").write_text("phi,eta_s\n0.8,100\n")
    (tmp_path / "notzarr").mkdir()
    (tmp_path / "notzarr" / "x.dat").write_text("1 2 3\n")
    _run_store(tmp_path / "run.zarr")
    _run_store(tmp_path / "other.zarr")
    return tmp_path


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else b"<dir>") for p in sorted(root.rglob("*"))}


def _refused(args: list[str], ws: Path, names: str) -> str:
    before = _tree(ws)
    res = CliRunner().invoke(app, args)
    out = res.output
    assert res.exit_code == 2, f"{args}: exit {res.exit_code}\n{out}"
    assert "Traceback" not in out and (res.exception is None or isinstance(res.exception, SystemExit)), out
    assert names in out, f"{args}: the message does not name {names!r}:\n{out}"
    assert _tree(ws) == before, f"{args}: something was written or changed"
    return out


BAD_TEXT = {"missing.toml": "no such file", "afolder": "is a folder", "binary.toml": "not a text file",
            "empty.toml": "is empty", "run.zarr": "is a folder (a run store)"}
TEXT_VERBS = {
    "run": lambda p: ["run", p, "-o", "new.zarr", "--no-progress"],
    "validate": lambda p: ["validate", p],
    "loop": lambda p: ["loop", p],
    "sweep": lambda p: ["sweep", p, "-o", "new.zarr", "--no-progress"],
    "converge": lambda p: ["converge", p, "-o", "new.zarr", "--no-progress"],
    "recipe --csv": lambda p: ["recipe", "fig1", "--smoke", "--csv", p, "-o", "new.zarr", "--no-progress"],
}


@pytest.mark.parametrize("verb", list(TEXT_VERBS))
@pytest.mark.parametrize("bad", list(BAD_TEXT))
def test_bad_text_input(ws, verb, bad):
    out = _refused(TEXT_VERBS[verb](bad), ws, bad)
    assert BAD_TEXT[bad] in out


BAD_STORE = {"nosuch.zarr": "no such store", "afile.txt": "is a file, not a zarr store",
             "notzarr": "not a zarr store (no zarr.json)", "run.zarr": "is a single run's store"}
STORE_VERBS = {
    "status": lambda p: ["status", p],
    "fit": lambda p: ["fit", p],
    "export": lambda p: ["export", p, "-o", "t.gsd"],
    "recipe --from": lambda p: ["recipe", "fig1", "--smoke", "--from", p, "-o", "new.zarr"],
}


@pytest.mark.parametrize(("verb", "bad"), [(v, b) for v in STORE_VERBS for b in BAD_STORE
                                           if (v, b) != ("export", "run.zarr")])  # a run store is export's input
def test_bad_store_input(ws, verb, bad):
    out = _refused(STORE_VERBS[verb](bad), ws, bad)
    assert BAD_STORE[bad] in out


def test_a_recipe_store_given_to_status_names_its_sweeps(ws):
    import zarr

    root = zarr.open_group(ws / "fig.zarr", mode="a")
    root.attrs["recipe_mode"] = "smoke"
    sweeps = root.require_group("sweeps")
    sweeps.require_group("bro").attrs["sweep"] = "{}"
    for verb in ("status", "fit"):
        out = _refused([verb, "fig.zarr"], ws, "fig.zarr")
        assert "is a recipe store" in out and "fig.zarr/sweeps/bro" in out


BAD_OUT = {  # --out value -> what the message says
    "afile.txt": "exists (a file); pass --overwrite",
    "other.zarr": "exists (a run store); pass --overwrite",
    "notzarr": "is a folder that is not a zarr store",
    "afile.txt/x.out": "is not a folder",
    "nodir/x.out": "does not exist; create it first",
    "/proc/x.out": "cannot write in /proc",
}
OUT_VERBS = {
    "run": (["run", "scene.toml", "--no-progress"], "scene.toml"),
    "sweep": (["sweep", "sweep.toml", "--no-progress"], "sweep.toml"),
    "converge": (["converge", "scene.toml", "--no-progress"], "scene.toml"),
    "recipe": (["recipe", "fig1", "--smoke", "--csv", "data.csv", "--no-progress"], "data.csv"),
    "export": (["export", "run.zarr"], "run.zarr"),
}


@pytest.mark.parametrize("verb", list(OUT_VERBS))
@pytest.mark.parametrize("bad", list(BAD_OUT))
def test_bad_output(ws, verb, bad):
    if bad.startswith("/proc") and not Path("/proc/self").exists():
        pytest.skip("no /proc here")
    args, _ = OUT_VERBS[verb]
    out = _refused(args + ["-o", bad], ws, bad)
    assert BAD_OUT[bad] in out


@pytest.mark.parametrize("verb", list(OUT_VERBS))
@pytest.mark.parametrize("overwrite", [False, True])
def test_never_over_its_own_input(ws, verb, overwrite):
    args, source = OUT_VERBS[verb]
    out = _refused(args + ["-o", source] + (["--overwrite"] if overwrite else []), ws, source)
    assert "is this command's input" in out


def test_never_over_a_folder_holding_its_input(ws):
    (ws / "afolder" / "scene.toml").write_text(SCENE)
    out = _refused(["run", "afolder/scene.toml", "-o", "afolder", "--overwrite"], ws, "afolder")
    assert "holds this command's input" in out
    out = _refused(["export", "run.zarr", "-o", "run.zarr/t.gsd"], ws, "run.zarr/t.gsd")
    assert "is inside this command's input" in out


def test_a_picture_or_table_beside_a_new_store_is_not_overwritten(ws):
    (ws / "conv.png").write_bytes(b"\x89PNG mine")
    out = _refused(["converge", "scene.toml", "-o", "conv.zarr"], ws, "conv.png")
    assert "--png conv.png: exists" in out
    (ws / "fig5.txt").write_text("my notes\n")
    out = _refused(["recipe", "fig5", "--smoke", "-o", "fig5.zarr"], ws, "fig5.txt")
    assert "table fig5.txt: exists" in out


def test_export_bad_format_and_point(ws):
    _refused(["export", "run.zarr", "-o", "t.x", "--format", "pdb"], ws, "--format pdb")
    out = _refused(["export", "run.zarr", "--point", "p", "-o", "t.gsd"], ws, "run.zarr")
    assert "--point is for a sweep store" in out
    _run_store(ws / "plain.zarr", trajectory=False)
    out = _refused(["export", "plain.zarr", "-o", "t.gsd"], ws, "plain.zarr")
    assert "has no trajectory" in out


def test_kn_over_p_help_and_note_say_what_is_calibrated(ws):
    res = CliRunner().invoke(app, ["converge", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0
    assert "scene's [stiffness] table or, without one, its defaults" in " ".join(res.output.replace("│", " ").split())
    # a scene without the table: the defaults are named before anything runs (here refused at --out)
    out = " ".join(_refused(["converge", "scene.toml", "--kn-over-p", "100,1000", "-o", "nodir/c.zarr"],
                            ws, "nodir/c.zarr").split())
    assert "no [stiffness] table: each k_n/P is calibrated with its defaults (tolerance = 0.05" in out


def test_a_store_of_another_recipe_mode_or_sweep_says_which(ws):
    import zarr

    zarr.open_group(ws / "fig4.zarr", mode="a").attrs["recipe_mode"] = "quick"
    out = " ".join(_refused(["recipe", "fig4", "--smoke", "-o", "fig4.zarr", "--no-progress"], ws, "fig4.zarr").split())
    assert "exists (a recipe store: it holds 'quick'-mode results and this is a 'smoke' run)" in out
    zarr.open_group(ws / "s.zarr", mode="a").attrs.update({"sweep": "{}", "sweep_name": "other", "sweep_digest": "x"})
    out = " ".join(_refused(["sweep", "sweep.toml", "-o", "s.zarr", "--no-progress"], ws, "s.zarr").split())
    assert "exists (a sweep store: of another sweep ('other')" in out


def test_status_prints_whole_point_names(tmp_path):
    from rheosim.results.store import SweepStore
    from rheosim.scene.sweep import parse_sweep

    sweep = parse_sweep({"name": "seeds", "base": {"system": {"n": 16, "phi": 0.7, "Pe": 0.05, "seed": 1},
                                                    "potentials": [{"kind": "harmonic"}], "run": {"strain": 0.01}},
                         "grid": {"system.phi": [0.70, 0.72], "system.Pe": [0.05, 0.5], "system.kT": [1.0],
                                  "system.seed": [1, 2, 3]}})
    st = SweepStore.create_or_open(tmp_path / "s.zarr", sweep)
    keys = [p.key for p in st.points]
    assert len(set(keys)) == 12 and len(keys[0]) > 40
    for width in (60, 80, 200):
        res = CliRunner().invoke(app, ["status", str(tmp_path / "s.zarr"), "--all"], env={"COLUMNS": str(width)})
        assert res.exit_code == 0, res.output
        for key in keys:
            assert key in res.output, (width, key, res.output)
