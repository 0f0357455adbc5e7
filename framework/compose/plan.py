"""The plan of one loop: the scene's components, the kernels the loop imports, and the run-time
arguments of ``run_chunk``, each declared by the component or feature that needs it.

Every feature module of the composer reads the plan and adds its pieces; nothing keeps a
positional argument list by hand: :attr:`Plan.args` is the list, in order, with who asked for each
argument, and :class:`~rheosim.compose.Composition` exposes it so that the Simulation binds its
arrays by name.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from rheosim.core.components import Boundary, Integrator, Noise, Observer, Potential
from rheosim.core.source_text import kernel_ref

# The arguments every chunk loop takes, with their meaning (Simulation binds them by these names)
CORE_ARGS = {
    "nsteps": "steps to run", "step0": "index of the first step", "record": "sample the observers",
    "pos": "positions (n, 2) [d], updated", "diam": "diameters (n,) [d]", "n_mobile": "mobile disks",
    "wall_sign": "+1 top, -1 bottom wall disk, 0 mobile (n,)", "iz_all": "1/zeta_i (n,)",
    "sz": "sqrt(zeta/zeta_i) (n,)", "force": "pair force (n, 2), scratch",
    "start": "neighbour list offsets (n + 1,)", "nbr": "neighbour list", "delta": "displacement since the "
    "list build (n, 2)", "ref_y": "y at the list build (n,)", "box": "cell and shear state (see Simulation)",
    "nl": "list state [rebuild, needed capacity, builds]", "gdot": "shear rate [1/time]", "dt": "time step",
    "skin": "Verlet skin [d]", "reach": "largest force range beyond contact [d]",
    "r_list": "list radius [d]", "max_step": "blow-up bound [d]", "min_ratio": "1 - run.max_overlap",
    "wall_layer": "wall thickness [d]", "noise_key": "noise seed key", "noise_amp": "noise amplitude",
    "every": "observers' sampling periods", "rows": "observers' rows filled",
}


@dataclass(frozen=True)
class Arg:
    """One run-time argument of ``run_chunk``: its name and who declared it."""

    name: str
    owner: str


def label(component) -> str:
    """``integrator 'heun'``: how messages and generated comments name a component."""
    return f"{component.component} {getattr(component, 'kind', type(component).__name__)!r}"


@dataclass
class Plan:
    """A scene's components and what the loop built from them needs."""

    potentials: list[Potential]
    noise: Noise | None
    boundary: Boundary
    integrator: Integrator
    observers: list[Observer]
    gap_check: bool = False
    sort: str = "none"  # run.sort resolved: "none", "cell" or "hilbert" (see sort.py)
    parallel: bool = False  # run.loop resolved: the multithreaded loop (see parallel.py)
    near: bool = False  # run.near_list resolved: the near list compiled in (set by build, see near.py)
    imports: dict[tuple[str, str], str] = field(default_factory=dict)
    args: list[Arg] = field(default_factory=list)
    # sorted loops: the per-disk arrays the sort permutes, (name, "pairs" for (m, 2) else "rows"),
    # declared by the features that hold them (the framework's below, the noise's batches)
    disk_arrays: list[tuple[str, str]] = field(default_factory=list)

    def __post_init__(self):
        self.adaptive = bool(self.integrator.adaptive)
        self.two_stage = self.integrator.force_evaluations == 2
        self.collisions = bool(self.integrator.collisions)  # the collision step (see collisions.py)
        # its first sweep with the integrator's crossing rule (collisions.py): the step keeps pos0
        self.crossing = self.collisions and bool(getattr(self.integrator, "crossing_code", "").strip())
        # the gap check: an adaptive integrator tests each attempt before accepting it ("forward"),
        # the fixed-step ones compare each listed pair's distance with the one it had at the
        # previous step ("history"); see gap_check.py
        self.gap_mode = None if not self.gap_check else ("forward" if self.adaptive else "history")
        self.scratch_cols = 5 if self.gap_mode == "history" else 4  # history: + the previous r^2
        self.mi = self.use(self.boundary.minimum_image, "bnd_minimum_image")
        # the cell lists' image shift (rheosim.geometry.pair_lists); a boundary without cell images has none
        self.image_shift = (self.use(self.boundary.image_shift, "bnd_image_shift") if self.boundary.cell_images
                            else None)
        self.wrap = self.use(self.boundary.wrap, "bnd_wrap")
        # the potentials' arguments of the force passes: their parameters (and n_mobile for bonds)
        self.pot_args = [f"P{k}" for k in range(len(self.potentials))]
        calls = [f"{self.use(p.kernel, f'pot{k}_kernel')}(r, dij, P{k})" for k, p in enumerate(self.potentials)
                 if not p.bonded]
        self.force_expr = " + ".join(calls) if calls else "0.0"
        # the squared distance below which a listed pair is in range (``dij``, ``rc = dij + reach``
        # in scope): d_ij^2 when every pair potential is contact-only, else (d_ij + reach)^2 with a
        # relative margin of 1e-10 (a pair at the edge of a potential's range is kept)
        pair_pots = [p for p in self.potentials if not p.bonded]
        self.range2 = ("dij * dij" if pair_pots and all(p.contact_only for p in pair_pots)
                       else "rc * rc * (1.0 + 1e-10)")
        bonds = [f"{self.use(p.kernel, f'pot{k}_kernel')}(r, dij, P{k})" for k, p in enumerate(self.potentials)
                 if p.bonded]
        self.bond_expr = " + ".join(bonds)  # '' without bonds (the passes then have no bond loop)
        if bonds:
            self.pot_args.append("n_mobile")
        self.moves_walls_y = bool(self.boundary.moves_walls_y)
        for name in CORE_ARGS:
            self.declare(name, "framework")
        self.sorted = self.sort != "none"
        if self.parallel and not self.sorted:  # the parallel move draws the noise by disk id
            self.declare("ids", "framework: parallel loop")
        if self.sorted:
            self.declare("ids", "framework: spatial sort")
            self.declare("sort_every", "framework: spatial sort")
            self.disk_arrays += [("pos", "pairs"), ("diam", "rows"), ("wall_sign", "rows"), ("iz_all", "rows"),
                                 ("sz", "rows"), ("ids", "rows")]

    def disk_index(self, i: str = "i") -> str:
        """The expression of disk ``i``'s permanent id in the loop (``ids[i]`` when sorted)."""
        return f"ids[{i}]" if self.sorted else i

    def use(self, func, alias: str) -> str:
        """Import a kernel into the loop module under ``alias``; returns the alias."""
        self.imports[kernel_ref(func)] = alias
        return alias

    def declare(self, name: str, owner: str) -> str:
        """Add a run-time argument of run_chunk (refused twice)."""
        if any(a.name == name for a in self.args):
            raise ValueError(f"{owner}: the loop argument {name!r} is already declared")
        self.args.append(Arg(name, owner))
        return name
