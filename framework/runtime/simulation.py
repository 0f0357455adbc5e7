"""Simulation: a validated scene composed into one compiled loop, run in chunks of steps."""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from rheosim.core.components import Context, ImposedStressWalls, WalledBoundary
from rheosim.compose import CompileError, Composition, compose
from rheosim.compose.errors import describe_compile_error
from rheosim.compose.near import near_mode
from rheosim.runtime.progress import Progress
from rheosim.core.registry import STRESS_OBSERVER, components
from rheosim.core.rng import seed_key
from rheosim.scene.rules import check_boundary_needs, choose_dt, gap_closure
from rheosim.scene.specs import SpecError, StiffnessSpec, parse_scene, scene_json
from rheosim.core.capabilities import features
from rheosim.runtime.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from rheosim.geometry.spatial_sort import sort_mode
from rheosim.runtime.parallel_mode import parallel_mode
from rheosim.gpu.backend import check_available, make_loop, unsupported
from rheosim.geometry.start_state import initial_state
from rheosim.core.state import State
from rheosim.compose.collision_state import CollisionState
from rheosim.compose.substep_state import SubstepState
from rheosim.core.loop_interface import FATAL, Box, Stop, new_box
from rheosim.geometry.pair_lists import build_list, check_cell_images
from rheosim.runtime.stops import START_OVERLAP, STATUS_MESSAGES, status_details


REACH_START_DISKS = 2000  # run.check_reach = "start"/"budget": the disks whose pairs are checked (the first ones)
REACH_BUDGET = 0.01  # run.check_reach = "budget": the checks' share of the wall time, at most


def check_walls_declared(boundary) -> None:
    """A boundary with walls derives from WalledBoundary (which declares wall_layer), one whose walls
    move in y from ImposedStressWalls (pressure, wall_drag_value): refused otherwise, naming it."""
    if boundary.walls() and not isinstance(boundary, WalledBoundary):
        raise SpecError(f"boundary {boundary.kind!r}: walls() is True but it does not derive from "
                        "rheosim.core.components.WalledBoundary, which declares the wall_layer the packing builds")
    if boundary.moves_walls_y and not isinstance(boundary, ImposedStressWalls):
        raise SpecError(f"boundary {boundary.kind!r}: moves_walls_y is True but it does not derive from "
                        "rheosim.core.components.ImposedStressWalls, which declares pressure and wall_drag_value")


class SimulationError(RuntimeError):
    """A run stopped because the state became unphysical; ``state`` is the last good state."""

    def __init__(self, message: str, state: State, step: int):
        super().__init__(message)
        self.state = state
        self.step = step


@dataclass
class Samples:
    """Time series of one observer: ``steps`` (n_samples,) and ``values`` (n_samples, n_columns)."""

    names: list[str]
    steps: np.ndarray
    values: np.ndarray


class Simulation:
    """A scene ready to run.

    >>> sim = Simulation(spec)             # a SceneSpec, or a dict/TOML-shaped mapping
    >>> sim.run(strain=1.0)                # or sim.run(steps=10_000)
    >>> sim.samples["stress"].values       # sampled S_xx, S_xy, S_yy
    """

    def __init__(self, spec, state: State | None = None, *, calibration: dict | None = None, given=None):
        """``spec``: a scene without a [stiffness] rule still to apply (a scene with one is built by
        :func:`rheosim.runtime.calibration.calibrated_simulation`, which runs the calibration first and passes
        its ``calibration`` record and the scene as ``given``); ``state``: the start (default: the
        scene's own packing)."""
        self.spec = parse_scene(spec)
        if self.spec.stiffness is not None:
            raise SpecError("stiffness: this scene's k_n is set by calibration runs, which come before the "
                            "Simulation is built: use rheosim.calibrated_simulation(spec) (rheosim run, sweeps "
                            "and recipes do)")
        check_walls_declared(self.spec.boundary)
        given = parse_scene(given) if given is not None else self.spec
        self.scene_json = scene_json(given)  # the scene as given (before any calibration): a resume matches it
        self.stiffness_rule = given.stiffness  # None unless built by calibrated_simulation
        self.calibration: dict = dict(calibration or {})  # [stiffness]: the calibrated k_n and its runs
        self.checkpoint_to = None  # run.checkpoint_every: where run_scene writes its checkpoints (rheosim.runtime.checkpoint)
        self.on_chunk = None  # called with the Simulation after each chunk (a sweep point's progress file); reads only
        self.scene_steps_done = 0  # steps of run_scene done (a resumed run goes on from there)
        self._in_scene = False  # [precision] extends the production in run_scene
        self._reach_checked = False  # run.check_reach = "start": done once
        self.reach_checks = 0  # reach checks made, and their seconds (run.check_reach)
        self.reach_check_seconds = 0.0
        self._reach_last_s = 0.0  # the last check's seconds, and the run's seconds since it ("budget")
        self._since_reach_s = 0.0
        self.stop_flag = None  # rheosim.runtime.interrupts.StopFlag: once set, stop at the end of the current chunk
        self.state = (state or initial_state(self.spec)).copy()
        if self.state.n_mobile != self.spec.system.n and state is None:
            raise SpecError(f"system.n = {self.spec.system.n} but the packing has {self.state.n_mobile} mobile disks")
        self.phi = self.state.phi
        images = check_cell_images(self.spec.boundary, self.state.Lx, self.state.Ly, self.state.offset)
        if images:
            raise SpecError(images)
        zeta_i = self._set_physics()
        self._check_bonds()
        self._set_modes()
        self._set_arrays(zeta_i)
        self._set_box()
        self._set_records()
        # state kept between chunks: an adaptive integrator's controller and noise stack (the
        # framework's sub-stepping loop), or an integrator's own
        integ = self.spec.integrator
        self.loop_state = (SubstepState(integ, self) if integ.adaptive else CollisionState(integ, self)
                           if integ.collisions else integ.loop_state(self))
        if self.spec.run.backend == "cuda":  # one block per system, or many for one large system
            self.gpu_loop = make_loop(self)
        self.precision = None  # a PrecisionOutcome after run_scene with a precision rule
        if self.spec.run.checkpoint_every is not None and self.spec.run.backend != "cpu":
            raise SpecError("run.checkpoint_every: checkpoints are written by the CPU loops; remove it or use "
                            "run.backend = 'cpu'")

    # ------------------------------------------------------------------ set-up steps (in this order)
    def _set_physics(self) -> np.ndarray:
        """The drag, the Context, the time step and the components' parameters; returns each disk's drag."""
        spec, st, system = self.spec, self.state, self.spec.system
        zeta_ref = system.zeta_mean() if not isinstance(system.drag, str) else 3 * math.pi / (1 - self.phi)
        zeta_i = zeta_ref * st.diameters if system.drag == "per_size" else np.full(st.diameters.shape, zeta_ref)
        self.zeta = zeta_ref
        self.gamma_dot = system.gamma_dot
        ctx = Context(kT=system.kT, shear_rate=self.gamma_dot, phi=self.phi, zeta=zeta_ref,
                      dt=math.nan, Lx=st.Lx, Ly=st.Ly, n_mobile=st.n_mobile,
                      d_min=float(st.diameters.min()), d_max=float(st.diameters.max()))
        self.adaptive = bool(spec.integrator.adaptive)
        check_boundary_needs(self)
        self.dt = choose_dt(self, ctx, float(zeta_i[:st.n_mobile].min()))
        ctx = Context(**{**ctx.__dict__, "dt": self.dt})
        self.context = ctx
        self.max_gap_closure = gap_closure(spec, ctx)
        self.potential_params = [p.parameters(ctx) for p in spec.potentials]
        self.observer_params = [o.parameters(ctx) for o in spec.observers]
        self.observer_columns = [o.values(ctx) for o in spec.observers]
        self.reaches = [float(p.reach(ctx)) for p in spec.potentials]
        self.reach = max(self.reaches)
        for p, r in zip(spec.potentials, self.reaches):  # the fast passes rely on it (Potential.contact_only)
            if p.contact_only and r != 0.0:
                raise ValueError(f"potential {p.kind!r} declares contact_only (force 0 beyond contact) but its "
                                 f"reach() is {r:g} d: set contact_only = False, or return 0 from reach()")
        # an adaptive integrator scales the noise by sqrt(h) itself: its amplitude is per unit time
        noise_ctx = Context(**{**ctx.__dict__, "dt": 1.0}) if self.adaptive else ctx
        self.noise_amp = spec.noise.amplitude(noise_ctx) if spec.noise is not None else 0.0
        self.noise_key = np.uint64(seed_key(system.seed))
        return zeta_i

    def _check_bonds(self) -> None:
        """A bonded potential pairs the mobile disks 2k and 2k + 1: an odd count would leave one alone."""
        if any(p.bonded for p in self.spec.potentials) and self.state.n_mobile % 2:
            raise SpecError(f"system.n = {self.state.n_mobile}: a bonded potential pairs the mobile disks 2k and "
                            "2k + 1, so their number must be even")

    def _set_modes(self) -> None:
        """The loop variant (parallel, sort, near list, backend) and its composition."""
        spec = self.spec
        n = self.state.diameters.shape[0]
        gap = self.max_gap_closure is not None
        self.parallel, self.threads = parallel_mode(spec, n, gap)
        # run.sort: the loop reorders the disks in space at list rebuilds (its own working arrays,
        # ``ids[k]`` the permanent id of the disk stored at k); self.state stays in id order
        found = features(spec.integrator, boundary=spec.boundary, observers=spec.observers,
                         potentials=spec.potentials)
        keep_order = {k: found[k] for k in ("pair_state", "foreign_images", "collisions", "bonds") if k in found}
        self.sort = (sort_mode(spec.run, n, self.adaptive, self.parallel, keep_order) if spec.run.backend == "cpu"
                     else "none")
        # run.near_list: the near list compiled into the loop, where it pays (see compose/near.py)
        self.near_list = near_mode(spec, n, gap, self.parallel)
        t0 = time.perf_counter()
        self.composition: Composition = compose(list(spec.potentials), spec.noise, spec.boundary,
                                                spec.integrator, list(spec.observers), gap_check=gap,
                                                sort=self.sort, parallel=self.parallel, near=self.near_list)
        self.compose_seconds = time.perf_counter() - t0
        self.gpu_loop = None
        if spec.run.backend == "cuda":  # the same run_chunk contract, generated for the GPU
            why = unsupported(spec, gap)
            if why:
                raise SpecError(f'run.backend = "cuda": {why}')
            check_available()

    def _set_arrays(self, zeta_i: np.ndarray) -> None:
        """The loop's per-disk arrays (in id order; a sorted loop gets them gathered, see _chunk_values)
        and the neighbour list's."""
        st = self.state
        n = st.diameters.shape[0]
        self.stored_ids = np.arange(n, dtype=np.int64)
        self._iz = 1.0 / zeta_i
        self._wall_sign = st.wall.astype(np.float64)
        self._sz = np.sqrt(self.zeta / zeta_i)
        self._force = np.zeros((n, 2))
        self._start = np.zeros(n + 1, dtype=np.int64)
        density = st.n_mobile / (st.Lx * st.Ly)
        self.r_list = float(st.diameters.max()) + self.reach + self.spec.run.skin
        self._nbr = np.zeros(int(n * density * math.pi * self.r_list**2) + 64, dtype=np.int64)
        self._delta = np.zeros((n, 2))
        self._ref_y = np.zeros(n)
        self._nl = np.array([1, 0, 0], dtype=np.int64)  # [rebuild needed, needed capacity, builds]
        self.gap_diagnostics = np.zeros(5)  # the worst closure of a stop: fraction, gap before, after, i, j
        self._r2hist = np.zeros(self._nbr.size)  # each listed pair's r^2 at the previous step (gap check)

    def _set_box(self) -> None:
        """The loop's box (rheosim.core.loop_interface.Box), with the imposed wall stress and the walls' drag
        of walls that move in y (refused when that drag is too light for dt)."""
        spec, st, ctx = self.spec, self.state, self.context
        p_wall = zeta_wall = 0.0
        if self.moving_walls:
            p_wall = float(spec.boundary.pressure)
            stiff = [p.stiffness(ctx) for p in spec.potentials if p.stiffness(ctx) is not None]
            k = max(stiff) if stiff else None
            zeta_wall = spec.boundary.wall_drag_value(ctx, k)
            ratio = self.dt * k * st.Lx / zeta_wall if k else 0.0
            # a wall pressed on ~Lx/d contacts of stiffness k: its explicit step is stable for
            # dt k n_c / zeta_w < 2 (measured: the mean load is 25 % off at a ratio of 4)
            if ratio > 1.0:
                raise SpecError(f"boundary.wall_drag = {zeta_wall:.3g} is too light for dt = {self.dt:.3g}: "
                                f"dt k Lx / zeta_w = {ratio:.2g} > 1 (k = {k:.3g}, Lx = {st.Lx:.3g}); "
                                f"raise it to at least {self.dt * k * st.Lx:.3g} or lower the time step")
        self.loop_box = new_box(Lx=st.Lx, Ly=st.Ly, off=st.offset, strain=st.strain,
                            band_half=spec.boundary.band_half_width(st.Ly), V=self.gamma_dot * st.Ly / 2,
                            strain_build=st.strain, p_wall=p_wall, zeta_wall=zeta_wall)

    def _set_records(self) -> None:
        """The observers' sample buffers and the run's clocks and counters."""
        spec = self.spec
        self._every = np.array([o.every for o in spec.observers], dtype=np.int64)
        self.samples: dict[str, Samples] = {}
        self._sample_lists = [[] for _ in spec.observers]
        self._sample_steps = [[] for _ in spec.observers]
        self.wall_seconds = 0.0  # of the runs, the compilation excluded (compile_seconds)
        self.cpu_seconds = 0.0  # the process's CPU time in the runs (all threads): core-seconds, whatever the load
        self.production_seconds = 0.0  # of the recorded runs
        self.compile_seconds = math.nan  # compiling (or loading from the cache) the loop, before the first step
        self.recorded_steps = 0
        self.steps_run = 0
        self._probe: Composition | None = None
        # observers sampled as the average over an adaptive macro step (Observer.time_average)
        self._averaged = [bool(self.adaptive and obs.n_accumulators and obs.time_average)
                          for obs in spec.observers]

    @classmethod
    def resume(cls, path) -> "Simulation":
        """The run of a checkpoint (rheosim.runtime.checkpoint, run.checkpoint_every), ready for ``run_scene``
        to go on where it stopped: the rest is the uninterrupted run's bit for bit."""
        state, meta, arrays = load_checkpoint(path)
        sim = cls(parse_scene(json.loads(meta["spec"])), state=state)
        sim.scene_json = meta["scene"]
        sim.calibration = meta["calibration"]
        if meta["stiffness_rule"] is not None:
            sim.stiffness_rule = StiffnessSpec(**meta["stiffness_rule"])
        sim.loop_box[:] = arrays["loop_box"]
        sim.stored_ids[:] = arrays["ids"]
        sim.gamma_dot = meta["gamma_dot"]
        for k in range(len(sim.spec.observers)):
            sim._sample_lists[k] = [arrays[f"samples_{k}_values"]]
            sim._sample_steps[k] = [arrays[f"samples_{k}_steps"]]
            obs = sim.spec.observers[k]
            if f"observer_state_{k}" in arrays:
                sim.observer_params[k][...] = arrays[f"observer_state_{k}"]
            elif not obs.keeps_rows and meta["recorded_steps"] > 0:  # an accumulated state (a correlator) lost
                raise CheckpointError(f"{path}: the checkpoint does not hold the state of observer {k} "
                                      f"({obs.kind!r}), which accumulates one (a checkpoint written before it "
                                      f"was kept); resuming would restart it empty: remove this checkpoint "
                                      f"and run from the start")
        sim.collect_samples()
        sim.steps_run, sim.recorded_steps = meta["steps_run"], meta["recorded_steps"]
        sim.wall_seconds, sim.production_seconds = meta["wall_seconds"], meta["production_seconds"]
        cpu = meta.get("cpu_seconds")  # absent or None: a checkpoint written before it was kept
        sim.cpu_seconds = math.nan if cpu is None else cpu
        sim.scene_steps_done = meta["scene_steps_done"]
        return sim

    # ------------------------------------------------------------------ set-up helpers
    @property
    def gamma_dot(self) -> float:
        """The shear rate [1/time]. It may be changed between runs (``sim.gamma_dot = 0.5``): the next
        chunk shears at the new rate (walls move at the new V = gamma_dot Ly / 2); the time step is
        kept, and the Dataset's J and eta use the rate at the time it is made."""
        return self._gamma_dot

    @gamma_dot.setter
    def gamma_dot(self, value: float) -> None:
        value = float(value)
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"gamma_dot must be a finite number >= 0, got {value!r}")
        self._gamma_dot = value
        if getattr(self, "loop_box", None) is not None:
            self.loop_box[Box.V] = value * self.loop_box[Box.Ly] / 2

    @property
    def list_capacity(self) -> int:
        """How many pairs the neighbour list holds now (it grows when a build overflows it)."""
        return int(self._nbr.size)

    @property
    def moving_walls(self) -> bool:
        """True when the walls move in y (an imposed normal stress: pressure_walls)."""
        return bool(self.spec.boundary.moves_walls_y)

    @property
    def integrator_stats(self) -> dict:
        """Counts of an adaptive integrator: accepted and rejected attempts, acceptance rate, the
        sub-step sizes (mean over accepted, smallest, largest, next proposed) [time], ``time`` the
        sum of the accepted sub-steps (= steps * dt up to rounding), ``noise_draws`` (fresh draws and
        bridge splits) and ``list_retries`` (attempts redone after a list rebuild); {} otherwise."""
        return self.loop_state.stats(self.state.step) if self.loop_state is not None else {}

    # ------------------------------------------------------------------ running
    def steps_for_strain(self, strain: float) -> int:
        """Number of steps that shear the cell by ``strain``."""
        if self.gamma_dot <= 0:
            raise ValueError("an unsheared scene has no strain clock: give steps")
        return int(math.ceil(strain / (self.gamma_dot * self.dt) - 1e-9))

    def run(self, steps: int | None = None, strain: float | None = None, record: bool = True,
            progress: bool | None = None) -> "Simulation":
        """Advance by ``steps`` (or by ``strain``), sampling the observers when ``record``.

        Raises SimulationError (with the last good state) if the state becomes unphysical.
        """
        if (steps is None) == (strain is None):
            raise ValueError("give exactly one of steps or strain")
        if strain is not None:
            steps = self.steps_for_strain(strain)
        if steps < 0:
            raise ValueError("steps must be >= 0")
        progress = self.spec.run.progress if progress is None else progress
        chunk = self.spec.run.chunk
        self.compile()  # before the clock starts: run times and steps/s are the steps' alone
        bar = Progress(steps, self.gamma_dot * self.dt) if progress else None
        remaining = int(steps)
        every = self.spec.run.checkpoint_every
        estimated = False  # the run's wall-time estimate, after its first chunk that took steps
        t_start, c_start = time.perf_counter(), time.process_time()
        try:
            while remaining > 0:
                self._check_reach()
                # run.checkpoint_every: chunks end at its multiples, where the list is rebuilt (rheosim.runtime.checkpoint)
                size = min(chunk, remaining, every - self.state.step % every) if every else min(chunk, remaining)
                t_chunk = time.perf_counter()
                done = self.advance_chunk(size, record)
                self._since_reach_s += time.perf_counter() - t_chunk
                remaining -= done
                if self._in_scene:
                    self.scene_steps_done += done
                if every and self.state.step % every == 0:
                    self._nl[0] = 1
                    if self.checkpoint_to is not None and self._in_scene:
                        save_checkpoint(self, self.checkpoint_to, self.scene_steps_done)
                if not estimated and done > 0 and remaining > 0:
                    estimated = True
                    self._check_wall_estimate(steps, done, bar)
                signum = self.stop_flag.signum if self.stop_flag is not None else 0
                if signum and remaining > 0:  # a signal (rheosim.runtime.interrupts): stop here
                    from rheosim.runtime.interrupts import Interrupted

                    raise Interrupted(signum, self.state.step)
                if bar:
                    bar.update(done)
                if self.on_chunk is not None:
                    self.on_chunk(self)
        finally:
            if bar:
                bar.close()
            self.wall_seconds += time.perf_counter() - t_start
            self.cpu_seconds += time.process_time() - c_start
            if record:
                self.production_seconds += time.perf_counter() - t_start
            self.collect_samples()  # samples of the good chunks survive a blow-up
        return self

    def _check_wall_estimate(self, steps: int, done: int, bar) -> None:
        """After a run's first chunk: its estimated wall time from the chunk's steps/s, printed by the
        progress display, and refused (SpecError, nothing more run) beyond run.max_wall_days."""
        rate = done / max(self.last_chunk_seconds, 1e-9)
        seconds = steps / rate
        if bar:
            bar.estimate(seconds, rate)
        bound = self.spec.run.max_wall_days
        if seconds > bound * 86400.0:
            from rheosim.runtime.progress import wall_text

            raise SpecError(f"run.max_wall_days: {steps:,} steps would take about {wall_text(seconds)} at the "
                            f"{rate:,.0f} steps/s measured over the first chunk ({done:,} steps), beyond "
                            f"run.max_wall_days = {bound:g}; shorten run.steps or run.strain (or check the time "
                            "step), or raise run.max_wall_days to confirm. The state is kept after that chunk.")

    def compile(self) -> float:
        """Compile the loop (or load it from the disk cache) by a call of zero steps, which changes
        no state; returns the seconds it took (``compile_seconds``, reported apart from run times)."""
        if math.isnan(self.compile_seconds):
            t0 = time.perf_counter()
            self.advance_chunk(0, False)
            self.compile_seconds = time.perf_counter() - t0
        return self.compile_seconds

    def scene_stages(self) -> list[tuple[int, bool]]:
        """The fixed stages of run_scene as (steps, recorded): equilibration (steps, then strain),
        then the least production; a [precision] rule may extend the last."""
        r = self.spec.run
        stages = []
        if r.equilibration_steps:
            stages.append((r.equilibration_steps, False))
        if r.equilibration_strain:
            stages.append((self.steps_for_strain(r.equilibration_strain), False))
        stages.append((r.steps if r.steps is not None else self.steps_for_strain(r.strain), True))
        return stages

    def run_scene(self) -> "Simulation":
        """Run the spec's equilibration (discarded) then its production (recorded); with a
        ``precision`` rule the production goes on until it is met (``self.precision`` says how)."""
        stages = self.scene_stages()
        skip = self.scene_steps_done  # a resumed run (rheosim.runtime.checkpoint) goes on from there
        self._in_scene = True
        try:
            for steps, recorded in stages:
                done = min(skip, steps)
                skip -= done
                if steps > done:
                    self.run(steps=steps - done, record=recorded)
            if self.spec.precision is not None:
                from rheosim.scene.precision import run_to_precision

                self.precision = run_to_precision(self, self.spec.precision)
        finally:
            self._in_scene = False
        return self

    def advance_chunk(self, nsteps: int, record: bool) -> int:
        chunk = self.chunk_begin(nsteps, record)
        t0 = time.perf_counter()
        if self.parallel:
            numba.set_num_threads(self.threads)
        try:
            out = (self.gpu_loop or self.composition).call(chunk["values"])
        except numba.core.errors.NumbaError as err:  # a plugin fragment that does not compile
            spec = self.spec
            parts = [*spec.potentials, spec.noise, spec.boundary, spec.integrator, *spec.observers]
            raise CompileError(describe_compile_error(err, self.composition, [c for c in parts if c is not None])) from None
        self.last_chunk_seconds = time.perf_counter() - t0
        return self.chunk_end(chunk, out)

    def chunk_begin(self, nsteps: int, record: bool) -> dict:
        """The arguments of one chunk (``values``) with its sample buffers and the last good state."""
        st = self.state
        step0 = st.step
        # an adaptive run resumed inside a macro step (after a list overflow) sampled it already,
        # except for the time-averaged observers, which write its sample at its end
        inside = self.loop_state is not None and self.loop_state.inside_step()
        resumed = [int(inside and not self._averaged[k]) for k in range(len(self.observer_columns))]
        bufs = []
        for k, cols in enumerate(self.observer_columns):
            every = self._every[k]
            first = -(-(step0 + resumed[k]) // every) * every
            nsamp = max(0, (step0 + nsteps - 1 - first) // every + 1) if record else 0
            bufs.append(np.zeros((nsamp, len(cols))))
        rows = np.zeros(len(bufs), dtype=np.int64)
        good = (st.positions.copy(), self.loop_box.copy(), self._delta.copy(), self._ref_y.copy(),
                self._nl.copy(), self.stored_ids.copy())
        good_loop = self.loop_state.snapshot() if self.loop_state is not None else None
        values = self._chunk_values(nsteps, step0, record, bufs, rows)
        return {"step0": step0, "record": record, "resumed": resumed, "bufs": bufs, "rows": rows, "good": good,
                "good_loop": good_loop, "values": values}

    def chunk_end(self, chunk: dict, out) -> int:
        """Book a chunk's result: samples, step count, state; a stop restores the last good state
        and raises SimulationError; returns the steps done."""
        st, spec = self.state, self.spec
        step0, record, resumed, bufs, rows = (chunk[k] for k in ("step0", "record", "resumed", "bufs", "rows"))
        good, good_loop = chunk["good"], chunk["good_loop"]
        status, done = out[0], out[1]
        if self.loop_state is not None:
            self.loop_state.returned(out[2:])
        if status in FATAL:
            bad_step = step0 + done
            if status == Stop.GAP:  # seen at the force pass that follows the step (or the chunk's last)
                bad_step -= 1
            details = status_details(self, status)
            st.positions[:], self.loop_box[:], self._delta[:], self._ref_y[:], self._nl[:], self.stored_ids[:] = good
            # the list and the gap history belong to the failed step: rebuild both on a rerun
            self._nl[0] = 1
            self._r2hist[:] = 0.0
            if good_loop is not None:
                self.loop_state.restore(good_loop)
            self._sync_state()
            msg = STATUS_MESSAGES[status].format(max_step=spec.run.max_step, dt=self.dt, skin=spec.run.skin,
                                                 max_overlap=spec.run.max_overlap, **details)
            if status in (Stop.BLOW_UP, Stop.ADAPTIVE_MIN_DT) and any(p.stiffness(self.context) is None for p in spec.potentials):
                if not np.all(np.isfinite(self.forces())):
                    msg = START_OVERLAP.format(step=st.step) + "; " + msg
            if status == Stop.OVERLAP and done == 0 and self.steps_run == 0:
                # the overlap was there before the first step: the start state, not the dynamics
                msg = (f"the given start state already has an overlap (d_ij - r)/d_ij beyond run.max_overlap = "
                       f"{spec.run.max_overlap}: relax it first (e.g. a short run with softer contacts or a larger "
                       f"run.max_overlap), or start from the built-in packing")
            raise SimulationError(f"stopped at step {bad_step}: {msg}. The state is kept at step "
                                  f"{st.step} (the last good one).", st.copy(), bad_step)
        if self.sort != "none":  # the working order back to id order
            st.positions[self.stored_ids] = chunk["values"]["pos"]
        st.step = step0 + done
        self.steps_run += done
        if record:
            self.recorded_steps += done
        for k, b in enumerate(bufs):
            nrow = int(rows[k])
            if nrow:
                every = self._every[k]
                first = -(-(step0 + resumed[k]) // every) * every
                self._sample_lists[k].append(b[:nrow].copy())
                self._sample_steps[k].append(first + every * np.arange(nrow, dtype=np.int64))
        self._sync_state()
        if status == Stop.LIST_FULL:  # neighbour list overflow: grow, rebuild at the next step
            self._nbr = np.zeros(int(self._nl[1] * 1.25) + 64, dtype=np.int64)
            self._r2hist = np.zeros(self._nbr.size)  # (checked before the failed build)
            self._nl[0] = 1
        return done

    def _check_reach(self) -> None:
        """run.check_reach: stop if a potential has a force beyond its declared reach (reach_check)."""
        mode = self.spec.run.check_reach
        if mode is False or (mode == "start" and self._reach_checked):
            return
        if mode == "budget" and self._reach_checked and self._since_reach_s < self._reach_last_s / REACH_BUDGET:
            return
        from rheosim.geometry.reach_check import reach_violation

        self._reach_checked = True
        t0 = time.perf_counter()
        hit = reach_violation(self.state, self.spec.boundary, self.spec.potentials, self.potential_params,
                              self.reaches, max_disks=None if mode is True else REACH_START_DISKS)
        self._reach_last_s = time.perf_counter() - t0
        self._since_reach_s = 0.0
        self.reach_checks += 1
        self.reach_check_seconds += self._reach_last_s
        if hit is not None:
            q, i, j, gap, f = hit
            pot = self.spec.potentials[q]
            raise SimulationError(
                f"run.check_reach: potential {pot.kind!r} (potentials[{q}]) has a force {f:.3g} on the pair ({i}, {j}) "
                f"at the gap {gap:.4g} d, beyond its declared reach {self.reaches[q]:.4g} d: the loop lists and "
                f"evaluates pairs only within the reach, so this force is missed; make {type(pot).__name__}.reach() "
                f"return at least {gap:.4g} d (use ctx.d_max for a range that scales with d_ij)",
                self.state.copy(), self.state.step)

    def _chunk_values(self, nsteps: int, step0: int, record: bool, bufs: list, rows: np.ndarray) -> dict:
        """The run-time arguments of run_chunk, by the names its components declared
        (``Composition.args``): the composer derives the list, the Simulation only names values."""
        st, spec = self.state, self.spec
        values = {
            "nsteps": nsteps, "step0": step0, "record": record, "pos": st.positions, "diam": st.diameters,
            "n_mobile": st.n_mobile, "wall_sign": self._wall_sign, "iz_all": self._iz, "sz": self._sz,
            "ids": self.stored_ids, "sort_every": spec.run.sort_every,
            "force": self._force, "start": self._start, "nbr": self._nbr, "delta": self._delta,
            "ref_y": self._ref_y, "box": self.loop_box, "nl": self._nl, "gdot": self.gamma_dot, "dt": self.dt,
            "skin": spec.run.skin, "reach": self.reach, "r_list": self.r_list, "max_step": spec.run.max_step,
            # bonded potentials alone: no pair force, so nothing to overlap (the overlap bound is off)
            "min_ratio": 0.0 if all(p.bonded for p in spec.potentials) else 1.0 - spec.run.max_overlap,
            "wall_layer": spec.boundary.wall_layer if isinstance(spec.boundary, WalledBoundary) else 0.0,
            "noise_key": self.noise_key, "noise_amp": self.noise_amp, "every": self._every, "rows": rows,
            "max_closure": self.max_gap_closure, "gap_diag": self.gap_diagnostics, "r2hist": self._r2hist,
        }
        if self.sort != "none":
            # the loop permutes its own copies, gathered here in its working order from the id-order
            # state (which the user may have changed between runs); advance_chunk scatters them back
            ids = self.stored_ids
            values.update(pos=st.positions[ids], diam=st.diameters[ids], wall_sign=self._wall_sign[ids],
                          iz_all=self._iz[ids], sz=self._sz[ids])
        if self.loop_state is not None:
            values.update(self.loop_state.values())
        values.update({f"P{k}": p for k, p in enumerate(self.potential_params)})
        values.update({f"Q{k}": q for k, q in enumerate(self.observer_params)})
        values.update({f"buf{k}": b for k, b in enumerate(bufs)})
        return values

    def _sync_state(self) -> None:
        self.state.offset = float(self.loop_box[Box.off])
        self.state.strain = float(self.loop_box[Box.strain])
        if self.moving_walls:  # the gap, and the free area between the wall planes with it
            gap = float(self.loop_box[Box.Ly])
            if self.state.area is not None:
                self.state.area += self.state.Lx * (gap - self.state.Ly)
            self.state.Ly = gap
        if self.loop_state is not None:
            self.state.integrator = self.loop_state.saved()

    def collect_samples(self) -> None:
        for k, obs in enumerate(self.spec.observers):
            if self._sample_lists[k]:
                values = np.concatenate(self._sample_lists[k])
                steps = np.concatenate(self._sample_steps[k])
            else:
                values = np.zeros((0, len(self.observer_columns[k])))
                steps = np.zeros(0, dtype=np.int64)
            self._sample_lists[k] = [values]
            self._sample_steps[k] = [steps]
            self.samples[obs.kind] = Samples(self.observer_columns[k], steps, values)

    # ------------------------------------------------------------------ reading the state
    def disk_id(self, k: int) -> int:
        """The permanent id (the index in ``state``) of the disk the loop stores at ``k``."""
        return int(self.stored_ids[k]) if 0 <= k < self.stored_ids.size else k

    @property
    def positions(self) -> np.ndarray:
        return self.state.positions.copy()

    @property
    def time(self) -> float:
        return self.state.step * self.dt

    def _evaluate(self):
        """Forces and the instantaneous stress tensor at the current state."""
        if self._probe is None:
            stress = components("observer")[STRESS_OBSERVER]()  # the spec's default observer
            self._probe = compose(list(self.spec.potentials), None, self.spec.boundary,
                                  self.spec.integrator, [stress])
        st = self.state
        n = st.diameters.shape[0]
        start = np.zeros(n + 1, dtype=np.int64)
        nbr = np.zeros(max(self._nbr.size, 64), dtype=np.int64)
        while True:
            count = build_list(self.spec.boundary, st.positions, st.diameters, st.Lx, st.Ly, st.offset,
                               self.reach + self.spec.run.skin, start, nbr)
            if count <= nbr.size:
                break
            nbr = np.zeros(count + 64, dtype=np.int64)
        force = np.zeros((n, 2))
        bonds = (st.n_mobile,) if any(p.bonded for p in self.spec.potentials) else ()  # Plan.pot_args
        res = self._probe.forces(st.positions, st.diameters, start, nbr, force, st.Lx, st.Ly,
                                 st.offset, self.loop_box[Box.band_half], self.reach, *self.potential_params,
                                 *bonds, True)
        area = st.Lx * 2 * self.loop_box[Box.band_half]
        s = np.array([[res[1], res[2]], [res[2], res[3]]]) / area
        return force, s

    def forces(self) -> np.ndarray:
        """Total pair force on each disk (N, 2) at the current state."""
        return self._evaluate()[0]

    def stress(self) -> np.ndarray:
        """Instantaneous particle-borne stress tensor S_ab (2, 2) over the stress region."""
        return self._evaluate()[1]

    def save_snapshot(self, path) -> None:
        self.state.save(path, scene_json(self.spec))

    @property
    def steps_per_second(self) -> float:
        return self.steps_run / self.wall_seconds if self.wall_seconds > 0 else math.nan
