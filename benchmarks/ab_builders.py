"""The list builders of this checkout against those of another revision, interleaved in one process:
median ns per disk and the median per-round ratio, full and half stencil.

    python benchmarks/ab_builders.py REV [--n 10000] [--rounds 25]

The disks are placed uniformly at random (phi = 0.8 by area, diameters uniform in [0.5, 1.5] d,
overlaps allowed: only the builders' speed is measured), Lees-Edwards offset 0.37 Lx, reach + skin
0.3 d. The two revisions' lists are checked equal first. Measured 2026-12-23 for the minimum image
written once (REV = 6796be7, N = 10^4, 25 rounds, five runs on the shared 2-core machine): full
stencil 1.02-1.07, half 0.99-1.03. With the builders' helpers not inlined (a mistake made and
undone while measuring) they took 1.8-2.4 times as long: the inlining is what makes them fast.
"""
from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def module_at(rev: str, name: str):
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:framework/geometry/neighbours.py"], check=True,
                         capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / f"{name}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rev")
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=25)
    args = ap.parse_args(argv)
    from rheosim.geometry import neighbours as new
    old = module_at(args.rev, "neighbours_old")
    rng = np.random.default_rng(1)
    n = args.n
    diam = rng.uniform(0.5, 1.5, n)
    L = float(np.sqrt(np.pi / 4 * np.sum(diam ** 2) / 0.8))
    pos = rng.uniform(-L / 2, L / 2, (n, 2))
    off = 0.37 * L
    start = np.zeros(n + 1, dtype=np.int64)
    nbr = np.zeros(60 * n, dtype=np.int64)
    lists = []
    for mod in (old, new):
        count = mod.build_pairs(pos, diam, L, L, off, True, 0.3, start, nbr)
        lists.append((count, start.copy(), nbr[:count].copy()))
        mod.build_pairs_half(pos, diam, L, L, off, True, 0.3, start, nbr)
    same = lists[0][0] == lists[1][0] and all(np.array_equal(a, b) for a, b in zip(lists[0][1:], lists[1][1:]))
    times = {(s, w): [] for s in ("full", "half") for w in ("old", "new")}
    for _ in range(args.rounds):
        for stencil in ("full", "half"):
            for who, mod in (("old", old), ("new", new)):
                f = mod.build_pairs if stencil == "full" else mod.build_pairs_half
                t0 = time.perf_counter()
                f(pos, diam, L, L, off, True, 0.3, start, nbr)
                times[(stencil, who)].append(time.perf_counter() - t0)
    print(f"lists equal: {same}")
    for stencil in ("full", "half"):
        a, b = np.array(times[(stencil, "old")]), np.array(times[(stencil, "new")])
        print(f"{stencil}: {args.rev} {np.median(a) / n * 1e9:.1f} ns/disk, this checkout "
              f"{np.median(b) / n * 1e9:.1f} ns/disk, median ratio {np.median(b / a):.3f}")


if __name__ == "__main__":
    main(sys.argv[1:])
