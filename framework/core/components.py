"""Base classes of the five component kinds, and the run-time context they read.

A component is a frozen pydantic model (its validated parameters) whose class variables
point at module-level Numba kernels. Kernels are plain ``@njit`` (no ``cache=True``): they are
compiled into the generated loop, which is the one thing cached, under a key that includes
their source, so an edit to a kernel (or anything it calls) can never leave a stale cache. The composer (:mod:`rheosim.compose`) emits straight-line
calls to those kernels into one compiled loop; a component the scene does not have emits
nothing. Units: mean diameter d = 1, fluid viscosity eta_f = 1; energies in the scene's kT.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar

from pydantic import BaseModel, ConfigDict, Field

from rheosim.core.images import offset_image_shift


@dataclass(frozen=True)
class Context:
    """Run-time quantities a component may need to compute its kernel parameters.

    kT: thermal energy (the energy unit of entropic potentials) [energy]
    shear_rate: imposed shear rate gamma_dot [1/time]
    phi: area fraction of mobile disks
    zeta: mean drag coefficient zeta = 3 pi eta_f d/(1 - phi) [force time/length]
    dt: time step [time] (nan while dt is being chosen)
    Lx, Ly: cell size [d]
    n_mobile: number of mobile disks
    d_min, d_max: smallest and largest diameter present [d] (a range set by d_ij, e.g. WCA's
    2^(1/6) d_ij, reaches (2^(1/6) - 1) d_max beyond contact)
    """

    kT: float
    shear_rate: float
    phi: float
    zeta: float
    dt: float
    Lx: float
    Ly: float
    n_mobile: int
    d_min: float
    d_max: float = 1.0


def system_label(noise_family: str | None, potential_families) -> str:
    """The system label of a scene: its noise's family ("brownian"), else "analogue" when a
    potential is of that family, else "rigid" (the label of a Dataset and a sweep's axis)."""
    if noise_family is not None:
        return noise_family
    return "analogue" if "analogue" in set(potential_families) else "rigid"


class Component(BaseModel):
    """Common base: frozen, unknown fields refused."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)
    component: ClassVar[str] = ""


class Potential(Component):
    """A central pair force. ``kernel(r, dij, p) -> f`` returns the repulsive magnitude.

    f > 0 pushes the pair apart; r is the centre distance and dij = (d_i + d_j)/2 [d];
    ``p`` is the tuple returned by :meth:`parameters`. The kernel returns 0 outside its range.
    """

    component: ClassVar[str] = "potential"
    kernel: ClassVar[Callable]
    family: ClassVar[str] = "rigid"  # "analogue": an entropic stand-in for Brownian contacts (the system label)
    stiffness_field: ClassVar[str | None] = None  # the field that is its contact stiffness k_n ([stiffness] sets it)
    needs_collisions: ClassVar[bool] = False  # a hard core: only an integrator with collisions keeps it
    # bonded: the force acts between bond partners only, the mobile disks 2k and 2k + 1 (ideal
    # dumbbells), at any distance, through the boundary's minimum image; ``kernel(r, dij, p)`` as
    # for pairs (f > 0 repulsive). It runs alone (no pair potential beside it: the partners would
    # interact as a pair too), in the serial fixed-step loops (rheosim.core.capabilities); reach() is 0
    # (it adds nothing to the pair lists) and the overlap bound does not apply (nothing to overlap)
    bonded: ClassVar[bool] = False
    # contact_only: the force is 0 for r >= d_ij whatever the parameters (reach() is then 0): the
    # loops' fast passes keep a listed pair on r^2 < d_ij^2 alone, without the reach and its margin
    contact_only: ClassVar[bool] = False
    # unbounded_at_contact: the force is infinite at r <= d_ij (entropic_log): a scene's own random
    # packing then opens every contact (rheosim.geometry.start_state), since a start with an overlap
    # has an infinite force; a given state must have none
    unbounded_at_contact: ClassVar[bool] = False

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        """Kernel parameters (a tuple of floats, passed as ``p``)."""
        raise NotImplementedError

    @property
    def contact_stiffness(self) -> float | None:
        """k_n [E/d^2]: the value of the field named by ``stiffness_field``, None without one."""
        return None if self.stiffness_field is None else float(getattr(self, self.stiffness_field))

    def with_contact_stiffness(self, kn: float) -> "Potential":
        """A copy with the contact stiffness set to ``kn`` (itself without a stiffness field)."""
        return self if self.stiffness_field is None else self.model_copy(update={self.stiffness_field: kn})

    def reach(self, ctx: Context) -> float:
        """Largest gap h = r - dij at which the force is non-zero [d]."""
        raise NotImplementedError

    def stiffness(self, ctx: Context) -> float | None:
        """Largest force gradient |df/dr| expected [force/length], for the time step; None if unbounded."""
        raise NotImplementedError


class Noise(Component):
    """A thermostat. ``kernel(key, step, i, amplitude) -> (dx, dy)``: random displacement of one step.

    Optional ``batch_kernel(key, step, amp, sz, out)``: fill every row i of ``out`` (n_mobile, 2)
    with exactly ``kernel(key, step, i, amp * sz[i])`` in one call; the loop then draws a step's
    noise for all disks at once, which vectorizes the generator. ``None``: per-disk calls.

    The index ``i`` the kernels receive is the disk's permanent id: in a spatially sorted loop
    (``run.sort``) the composer passes ``ids[i]``, so a disk's noise does not depend on where it
    is stored. Optional ``batch_kernel_at(key, step, amp, sz, ids, out)``: row i gets exactly
    ``kernel(key, step, ids[i], amp * sz[i])``; a sorted loop uses it, and without it calls the
    per-disk kernel (the plain ``batch_kernel`` numbers rows by their index, which sorting moves).
    """

    component: ClassVar[str] = "noise"
    family: ClassVar[str] = "brownian"  # the system label of a scene with this noise (not a component name)
    kernel: ClassVar[Callable]
    batch_kernel: ClassVar[Callable | None] = None
    batch_kernel_at: ClassVar[Callable | None] = None

    def amplitude(self, ctx: Context) -> float:
        """Displacement scale a such that the displacement of disk i is a * sqrt(zeta/zeta_i) * N(0,1)."""
        raise NotImplementedError


class Boundary(Component):
    """Cell boundaries: minimum image, wrapping, box motion and the stress-averaging region.

    Kernels (all scalar, module-level):
    ``minimum_image(dx, dy, Lx, Ly, offset) -> (dx, dy)``;
    ``image_shift(Lx, Ly, offset) -> s`` the shift along x of the image across y (see cell_images);
    ``wrap(x, y, Lx, Ly, offset) -> (x, y)``;
    ``stress_weight(yi, yj, band_half) -> w`` the fraction of the pair's segment inside the region.
    """

    component: ClassVar[str] = "boundary"
    periodic_y: ClassVar[bool]
    moves_image: ClassVar[bool]  # the image above moves with the shear (Lees-Edwards)
    minimum_image: ClassVar[Callable]
    wrap: ClassVar[Callable]
    # The images as the neighbour lists see them. With ``cell_images`` (the default) they are those
    # of a cell periodic in x and, when periodic_y, across y with the image above shifted along x
    # by ``image_shift(Lx, Ly, offset) -> s`` (the default returns the box offset: Lees-Edwards);
    # the cell lists (serial, threaded, sorted, GPU) build their stencils from that shift and
    # ``minimum_image`` must agree with it (checked when a Simulation is built). A boundary whose
    # images are of another form sets ``cell_images = False``: its lists are built by testing
    # every pair with its own ``minimum_image`` (the modes that need cells refuse it,
    # rheosim.core.capabilities).
    cell_images: ClassVar[bool] = True
    image_shift: ClassVar[Callable] = offset_image_shift
    stress_weight: ClassVar[Callable | None] = None  # None: the whole cell, weight 1
    moves_walls_y: ClassVar[bool] = False  # the walls move in y (an imposed normal stress)

    # Fragments of the step loop (source text; empty: nothing emitted). They may read the loop's
    # state (pos, force, delta, ref_y, wall_sign, n, n_mobile, Lx, Ly, off, strain, gdot, dt, V,
    # band_half, box) and ``{wrap}``, the boundary's wrap kernel:
    # ``image_next`` sets ``off_next``, the image offset at t + dt with which a step's new positions
    # are wrapped (default: the offset does not move); ``box_advance`` advances the box state after
    # the step (Lees-Edwards: the offset); ``wall_motion`` moves the wall disks after the mobile
    # ones (may set ``status`` and ``break``); ``after_step`` runs after the step's samples;
    # ``chunk_init`` and ``chunk_end`` at the start and end of each compiled chunk.
    image_next: ClassVar[str] = "off_next = off"
    box_advance: ClassVar[str] = ""
    wall_motion: ClassVar[str] = ""
    after_step: ClassVar[str] = ""
    chunk_init: ClassVar[str] = ""
    chunk_end: ClassVar[str] = ""
    # names its fragments set that observers may read, with their meaning
    provides: ClassVar[dict[str, str]] = {}

    def walls(self) -> bool:
        """True when the boundary owns glued wall disks moving at +-V."""
        return False

    def band_half_width(self, Ly: float) -> float:
        """Half-width of the stress-averaging band [d] (Ly/2 for the whole cell)."""
        return 0.5 * Ly


class WalledBoundary(Boundary):
    """A boundary with rough walls of glued disks (``walls()`` is True): the packing builds a wall layer
    of ``wall_layer`` on each side of the cell (rheosim.geometry.start_state), and the loop stops a mobile disk
    that escapes beyond it. The built-in ``walls`` and ``pressure_walls`` derive from it; a plugin's
    walled boundary must too (a Simulation refuses one that says walls() without it)."""

    wall_layer: float = Field(1.5, gt=0.5, le=5.0, description="thickness of each wall layer [d]")

    def walls(self) -> bool:
        return True


class ImposedStressWalls(WalledBoundary):
    """Walls that move in y under an imposed normal stress (``moves_walls_y``): the stress ``pressure``
    and the walls' drag ``wall_drag_value(ctx, k)``, which the Simulation writes into the box (its
    ``p_wall`` and ``zeta_wall``) for the boundary's fragments."""

    moves_walls_y: ClassVar[bool] = True
    pressure: float = Field(..., gt=0, description="imposed normal stress P on each wall [E/d^2]")

    def wall_drag_value(self, ctx: Context, k: float | None) -> float:
        """zeta_w [force time/length] of each wall in y (k: the stiffest potential's stiffness, None
        for one unbounded at contact)."""
        raise NotImplementedError


class Integrator(Component):
    """One overdamped step, as source fragments the composer fuses into the step loop.

    Cost and structure (class variables; the composer emits only what they ask for):

    ``force_evaluations`` (1 or 2): pair-force passes per step. With 1, ``displacement`` is the
    step. With 2, ``displacement`` is the predictor: the composer moves a copy of the disks to
    r* = r + (ddx, ddy) (wrapped with the Lees-Edwards offset of the end of the step), evaluates
    the forces there with the same neighbour list (whose rebuild criterion then also covers the
    predicted displacement) and runs ``corrector``, which sets the step's ``ddx, ddy``. A
    one-evaluation scene compiles no second force pass. Observers sample the start-of-step
    positions and forces (the first evaluation), except those with ``time_average`` (the
    stress), which sample the average of the two evaluations: the force the step applies.

    ``noise_steps`` (>= 1): the step reads the noise of this many consecutive steps,
    n, n+1, ...: ``nx0, ny0`` (step n), ``nx1, ny1`` (step n+1), ... Each is drawn from the
    counter-based generator at its own step, so nothing is stored between steps and the result
    does not depend on the chunking; with a batch noise one batch per step is drawn and the
    others are reused from the previous steps.

    Fragments (source text) may use ``x, y, fx, fy`` (start-of-step position and force on disk
    i), ``iz`` (1/zeta_i), ``gdot``, ``dt`` and ``{noise}``; ``corrector`` also ``px, py`` (the
    predictor's displacement, unwrapped: the predicted position is (x + px, y + py)) and
    ``fx2, fy2`` (the force at the predicted positions). ``{noise}`` is replaced by the draws
    followed by ``noise_update`` (which adds them to ``ddx, ddy``), or by nothing when the
    scene has no noise; in ``corrector`` it gives the same numbers as in ``displacement``.
    ``order`` states the order and the cost per step, for people.

    ``adaptive`` (default False): an embedded pair with step-size control. It needs
    ``force_evaluations == 2`` and ``noise_steps == 1``: ``displacement`` is the lower-order
    step (Euler), ``corrector`` the higher-order one (Heun), and their difference per disk is
    the local error estimate. The composer then emits, for this integrator only, the adaptive
    loop: ``dt`` becomes the *macro step* (the clock of the schedule: observers sample, chunks
    end and ``run(steps=n)`` advances the time by n dt exactly on its multiples), inside which
    sub-steps of variable size h <= dt are attempted, accepted when
    max_i |r_heun - r_euler| <= ``tolerance`` and otherwise rejected and retried smaller;
    ``dt`` in the fragments is the attempt's h. The noise of an attempt is the increment of
    one Brownian path over [t, t + h], sampled lazily (rejection sampling with memory,
    Rackauckas & Nie 2017; Sammüller & Schmidt, J. Chem. Phys. 154, 2021): fresh draws are
    keyed by a persisted draw counter, a rejected increment is split with a Brownian bridge,
    and the parts not yet used wait on a stack, so rejections do not bias the noise. The
    integrator instance must then define the fields ``tolerance`` [d], ``dt_min`` and
    ``dt_initial`` (None: defaults) and the class variables ``safety``, ``factor_min``,
    ``factor_max`` and ``error_exponent`` of the controller
    h_new = h * clip(safety * E^-error_exponent, factor_min, factor_max), E = error/tolerance,
    and ``error_code``: the local error of disk i, ``e2`` [d^2], from the corrector's move
    ``ddx, ddy`` and the predictor's ``px, py`` (rheosim.compose.substep_loop.DIFFERENCE_ERROR:
    their squared difference). The loop itself, and its state between chunks
    (rheosim.compose.substep_state), are the framework's (rheosim.compose.substep_loop).

    ``collisions`` (default False): a hard core. After each step's move the framework's collision
    step (rheosim.compose.collisions) parts every overlapping listed pair along its line of
    centres, in sweeps, until none overlaps by more than ``tolerance`` d_ij (the instance's field;
    ``max_sweeps`` sweeps at most, else the run stops); ``resolve_code`` is the rule of one pair:
    from ``ov`` = d_ij - r, ``izi``, ``izj`` (1/zeta, 0 for a wall disk), ``dx, dy, r, dij, i, j``
    it sets ``si`` and ``sj``, the moves of i and j apart [d]. The separations made are the
    collisional forces F = (si + sj)/((izi + izj) dt) the observers' pair fragments see. One-stage
    integrators only; the counts are in ``Simulation.integrator_stats`` and the Dataset.

    ``crossing_code`` (default empty, with ``collisions``): the rule of the first sweep, for a pair
    that may have touched *during* the step, not only at its end. It reads the pair's gaps
    ``h0`` = r - d_ij at the step's start and ``h1`` now (after the move) [d], ``drel_dt`` = the
    pair's relative diffusivity times dt, (var_i + var_j)/2 from the step's noise [d^2], ``izi``,
    ``izj``, ``dij``, and ``e1``, an exponential number of mean 1 keyed by the pair's ids and the
    step (rheosim.core.rng.pair_exponential; drawn only where h1 < 0 or h0 h1 < 40 drel_dt, else
    the pair is left alone); it sets ``ov``, the separation the pair needs [d] (none if <= 0),
    which ``resolve_code`` then shares. The later sweeps are the plain ones, and they check every
    pair that overlapped after the move, whatever the rule made of it. With a crossing rule a pair
    may end the step apart, so the collisional force acts at contact: the observers' lever arm
    ``dx, dy`` is the contact vector d_ij e along the line of centres (``r`` stays the pair's
    separation). ``drel_dt`` assumes the noise's convention, a kick amp sqrt(zeta/zeta_i) N(0, 1)
    per component (Noise.amplitude; the brownian noise's). Refused without ``collisions``.
    """

    component: ClassVar[str] = "integrator"
    displacement: ClassVar[str]
    corrector: ClassVar[str] = ""
    force_evaluations: ClassVar[int] = 1
    noise_steps: ClassVar[int] = 1
    noise_update: ClassVar[str] = "ddx += nx0\nddy += ny0"
    order: ClassVar[str] = ""
    weak_order: ClassVar[int] = 1  # the weak order of convergence (rheosim converge fits dt^weak_order)
    adaptive: ClassVar[bool] = False
    loop_args: ClassVar[tuple[str, ...]] = ()  # run_chunk arguments of its own (bound by loop_state)
    error_code: ClassVar[str] = ""  # adaptive: the local error estimate e2 [d^2] of one disk (see above)
    collisions: ClassVar[bool] = False  # a hard core kept by the framework's collision step (see above)
    resolve_code: ClassVar[str] = ""  # collisions: the moves si, sj [d] that part one overlapping pair
    crossing_code: ClassVar[str] = ""  # collisions: the first sweep's separation ov [d] of a pair (see above)
    dt: float | None = Field(None, gt=0, description="time step [time]; default dt_fraction * zeta/k")
    dt_fraction: float = Field(
        0.05, gt=0, le=1.0, description="dt as a fraction of zeta/k (k: the stiffest potential) [-]"
    )

    def loop_state(self, sim):
        """State kept between compiled chunks (None: none). An object with ``values()`` (the
        ``loop_args`` by name), ``snapshot()``/``restore(s)`` (a stop keeps the last good one),
        ``returned(extra)`` (what run_chunk returns after status and done), ``saved()`` (kept in
        State.integrator), ``stats(steps)``, ``inside_step()`` and ``stop_details()``; an adaptive
        integrator's is the framework's (rheosim.compose.substep_state.SubstepState)."""
        return None


class Observer(Component):
    """A sampled quantity, as code fragments fused into the step loop.

    ``values(ctx)`` names the columns of one sample, written to the row ``{row}`` of the
    buffer ``{buf}``; ``{p}`` is the tuple from :meth:`parameters`. Fragments (source text):
    ``pair_code`` runs, on sample steps, for every pair of the neighbour list (test ``r`` against
    the range yourself) with ``i, j, dx, dy`` (r_i - r_j), ``r, dij, f`` (repulsive magnitude),
    ``fx, fy`` (force on i) and ``w`` (stress-region weight); it may update the local
    accumulators ``{acc0}``... (``n_accumulators`` of them, zeroed each sample, pair loop only).
    ``particle_code`` runs for each mobile disk after the forces, with ``i, x, y, fx, fy`` and
    the drift velocity ``ux, uy``; it writes to ``{buf}[{row}, k]`` directly.
    ``finish_code`` runs once per sample with the accumulators, ``inv_area``, ``n_mobile``,
    ``Lx, Ly``. Buffers start at zero.

    ``kernels`` (default none): module-level ``@njit`` functions the fragments may call, by the
    field names ``{name}`` given as keys (the loop imports each, as for a potential's kernel).
    ``keeps_rows`` (default True): each sample is a row of the buffer, and the Simulation keeps the
    rows as ``samples``. False: the loop counts no rows, so no sample is kept (memory does not grow
    with the run); ``{row}`` stays 0 and ``{buf}`` is scratch, zero at each chunk's start. Such an
    observer keeps its results in the float64 array its ``parameters`` returns (``{p}``): a
    Simulation calls ``parameters`` once and passes that same array to every chunk, so state in it
    survives chunking; ``dataset`` reads it back from ``sim.observer_params``.

    ``time_average`` (default False): the accumulators of a sample are those of the force the
    scheme applies over the step, not of the start of the step alone. With a two-stage integrator
    (Heun) that is the average of the two evaluations, (a(r_n) + a(r*))/2; with the adaptive one,
    the average over the sampled macro step of that over each accepted sub-step h_k,
    sum_k h_k (a(r_k) + a(r*_k)) / (2 dt). With one evaluation per step it changes nothing. Set it
    for quantities additive over pairs whose balance with the motion matters (the stress): for a
    force with a jump (entropic_log at eps_c) a pair slides along the jump, and the start of the
    step alone sees it mostly on one side (adaptive_heun gave half the pressure; docs/stability.md).
    """

    component: ClassVar[str] = "observer"
    n_accumulators: ClassVar[int] = 0
    # its pair_code also runs for each bond of a bonded potential (a force-weighted sum, the stress):
    # in the bond pass the locals are those of a pair (i, j, dx, dy, r, dij, f, fx, fy, w, yi)
    bond_pairs: ClassVar[bool] = False
    pair_code: ClassVar[str] = ""
    particle_code: ClassVar[str] = ""
    finish_code: ClassVar[str] = ""
    time_average: ClassVar[bool] = False
    units: ClassVar[dict[str, str]] = {}  # column -> units string of the Dataset (default "")
    summary: ClassVar[bool] = True  # False: series only (no per-column means), e.g. a trajectory
    needs: ClassVar[tuple[str, ...]] = ()  # names the fragments read from the boundary (Boundary.provides)
    kernels: ClassVar[dict] = {}  # field name -> module-level @njit function the fragments call
    keeps_rows: ClassVar[bool] = True  # False: no sample rows kept; state lives in the parameters array
    every: int = Field(10, ge=1, description="sampling period [steps]")

    def values(self, ctx: Context) -> list[str]:
        """Column names of one sample (with ``summary``, they must not depend on ``ctx``)."""
        raise NotImplementedError

    # -- what the observer reports (read by rheosim.results.io and the sweep store; see docs/plugin-guide.md)
    def summaries(self) -> list[tuple[str, str, str]]:
        """(name, units, long_name) of the scalar summaries, each with a ``<name>_err`` twin, that this
        observer puts in a run's Dataset and so in a sweep's summary grid. Default: ``<kind>_<column>``
        for each column when ``summary``, none otherwise."""
        if not self.summary:
            return []
        return [(f"{self.kind}_{c}", self.units.get(c, ""), f"{self.kind} observer: {c}") for c in self.values(None)]

    def dataset(self, samples, sim, out) -> None:
        """Add this observer's variables to a run's Dataset: ``samples`` (its Samples: names,
        steps, values), ``sim`` the finished Simulation, ``out`` a :class:`rheosim.core.dataset_parts.DatasetParts`.
        Default: the mean and error of each column (the :meth:`summaries`) and its time series, or,
        without ``summary``, :meth:`dataset_variables`."""
        from rheosim.core.dataset_parts import TIME_UNITS

        if not self.summary:
            data, coords = self.dataset_variables(samples.steps, samples.values, sim)
            out.data.update(data)
            out.coords.update(coords)
            return
        for c, col in enumerate(samples.names):
            name = f"{self.kind}_{col}"
            units = self.units.get(col, "")
            out.mean(name, samples.values[:, c], units, f"{self.kind} observer: {col}")
            out.series(f"{name}_series", samples.values[:, c], units, f"{self.kind} observer: {col}, time series",
                       dim=f"{self.kind}_sample")
        out.coord(f"{self.kind}_time", f"{self.kind}_sample", samples.steps * sim.dt, units=TIME_UNITS)

    def dataset_variables(self, steps, values, sim) -> tuple[dict, dict]:
        """(data variables, coordinates) of an observer without ``summary``; default: the raw table."""
        from rheosim.core.dataset_parts import TIME_UNITS
        import numpy as np

        dim, col = f"{self.kind}_sample", f"{self.kind}_column"
        names = self.values(sim.context)
        data = {f"{self.kind}_values": (("phi", "Pe", dim, col), values[None, None],
                                        {"long_name": f"{self.kind} observer: samples"})}
        coords = {f"{self.kind}_time": (dim, steps * sim.dt, {"units": TIME_UNITS}),
                  col: (col, np.array(names, dtype=object))}
        return data, coords

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        """Scalars the fragments read as ``{p}[k]`` (a tuple; or a float64 array, which the same
        Simulation passes to every chunk: see ``keeps_rows``)."""
        return ()
