"""Validated scene specs: the system, its components (chosen by ``kind``) and the run.

TOML files and Python objects share one schema. The component unions are built from the
registry, so a third-party plugin's spec validates exactly like a built-in one. Units: mean
diameter d = 1, fluid viscosity eta_f = 1, energies in kT (Pe = eta_f gamma_dot d^3 / kT).
"""
from __future__ import annotations

import functools
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, model_validator

from rheosim.core.capabilities import refused_text
from rheosim.scene.precision import PrecisionSpec
from rheosim.core.registry import STRESS_OBSERVER, components, on_register
from rheosim.scene.spec_errors import error_lines, show


class SpecError(ValueError):
    """A spec was refused; the message names each offending field and why.

    ``fields``: (path in the input, line of the message) per offending field, when known.
    """

    def __init__(self, message: str, fields: list[tuple[tuple, str]] | None = None):
        super().__init__(message)
        self.fields = list(fields or [])


# Strict: numbers are numbers (no "0.7" -> 0.7, no true -> 1; an int where a float goes is fine),
# NaN and inf are refused, unknown fields are refused. The component base class has the same.
STRICT = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

# Diameters are in units of the mean diameter d, drawn uniformly in [d_min, d_max] (SPEC.md 1:
# [0.5 d, 1.5 d]). These bounds keep that unit meaningful: a size ratio up to 9, and a mean
# (d_min + d_max)/2 within 5 % of d.
D_MIN_RANGE = (0.2, 1.0)
D_MAX_RANGE = (1.0, 1.8)
D_MEAN_TOLERANCE = 0.05
_D_WHY = ("{value} mean diameters is not a polydispersity: diameters are in units of their mean d, drawn "
          f"uniformly in [d_min, d_max] (SPEC.md: [0.5, 1.5]); keep {D_MIN_RANGE[0]} <= d_min <= {D_MIN_RANGE[1]} "
          f"<= d_max <= {D_MAX_RANGE[1]}")


class _Frozen(BaseModel):
    model_config = STRICT


class SystemSpec(_Frozen):
    """The suspension: disks, packing fraction, temperature and shear."""

    n: int = Field(400, ge=2, le=10_000_000, description="number of mobile disks [-]")
    phi: float = Field(0.80, gt=0.0, lt=0.9, description="area fraction of mobile disks, 0 < phi < 0.9 [-]")
    kT: float = Field(1.0, ge=0.0, description="thermal energy kT [E, the energy unit]; 0 for athermal scenes")
    Pe: float | None = Field(
        None, ge=0.0, le=1e8, description="Peclet number eta_f gamma_dot d^3 / kT [-]; give Pe or shear_rate"
    )
    shear_rate: float | None = Field(None, ge=0.0, description="imposed shear rate gamma_dot [1/time]")
    seed: int = Field(0, ge=0, lt=2**63, description="seed of the initial packing and of the noise [-]")
    d_min: float = Field(0.5, ge=D_MIN_RANGE[0], le=D_MIN_RANGE[1],
                         description="smallest diameter [d, the mean diameter]; diameters are uniform in "
                         "[d_min, d_max] with mean (d_min + d_max)/2 = 1 (within 5 %)",
                         json_schema_extra={"bounds_reason": _D_WHY})
    d_max: float = Field(1.5, ge=D_MAX_RANGE[0], le=D_MAX_RANGE[1],
                         description="largest diameter [d, the mean diameter]",
                         json_schema_extra={"bounds_reason": _D_WHY})
    sizes: Literal["stratified", "independent"] = Field(
        "stratified",
        description="how the n diameters are drawn: 'stratified', one in each of n equal slices of "
        "[d_min, d_max] (the sample's mean diameter is 1 to O(1/n), so seeds differ only in arrangement "
        "and noise), or 'independent' uniform draws (the mean scatters by 2 % at n = 200, and every stress with it)")
    aspect: float = Field(1.0, gt=0.05, le=20.0, description="cell height over width Ly/Lx [-]")
    drag: Literal["uniform", "per_size"] | float = Field(
        "uniform",
        description="drag zeta: 'uniform' 3 pi eta_f d/(1-phi) for every disk (the paper), "
        "'per_size' 3 pi eta_f d_i/(1-phi), or an explicit value [force time/length]",
    )

    @model_validator(mode="after")
    def _check(self):
        if self.Pe is not None and self.shear_rate is not None:
            raise ValueError("give either system.Pe or system.shear_rate, not both")
        if self.Pe is None and self.shear_rate is None:
            raise ValueError("give system.Pe (needs kT > 0) or system.shear_rate")
        if self.Pe is not None and self.kT <= 0:
            raise ValueError("system.Pe needs system.kT > 0; give shear_rate for an athermal scene")
        if self.d_min > self.d_max:
            raise ValueError(f"system.d_min = {self.d_min} exceeds system.d_max = {self.d_max}")
        mean = 0.5 * (self.d_min + self.d_max)
        if abs(mean - 1.0) > D_MEAN_TOLERANCE:
            raise ValueError(
                f"system.d_min, system.d_max: the mean diameter (d_min + d_max)/2 = {mean:.4g} should be 1, "
                f"the length unit; give d_min + d_max = 2 (d_min = {2 - self.d_max:.4g} for d_max = {self.d_max:.4g}, "
                f"or d_max = {2 - self.d_min:.4g} for d_min = {self.d_min:.4g})")
        if not isinstance(self.drag, str) and not (self.drag > 0 and math.isfinite(self.drag)):
            raise ValueError("system.drag must be 'uniform', 'per_size' or a positive number")
        return self

    @property
    def gamma_dot(self) -> float:
        """Shear rate gamma_dot [1/time] (eta_f = d = 1)."""
        return float(self.shear_rate) if self.shear_rate is not None else float(self.Pe) * self.kT

    @property
    def peclet(self) -> float:
        """Pe = gamma_dot / kT, NaN for athermal scenes."""
        return self.gamma_dot / self.kT if self.kT > 0 else math.nan

    def zeta_mean(self) -> float:
        """Reference drag 3 pi eta_f d/(1 - phi) (or the explicit value) [force time/length]."""
        if isinstance(self.drag, float | int) and not isinstance(self.drag, bool):
            return float(self.drag)
        return 3.0 * math.pi / (1.0 - self.phi)


class RunSpec(_Frozen):
    """How long to run, what to discard, and the safety bounds."""

    strain: float | None = Field(None, gt=0, description="production length as shear strain [-]")
    steps: int | None = Field(None, ge=1, description="production length in steps [-] (needed when unsheared)")
    equilibration_strain: float = Field(0.0, ge=0, description="strain run and discarded first [-]")
    equilibration_steps: int = Field(0, ge=0, description="steps run and discarded first [-]")
    chunk: int = Field(10_000, ge=1, le=10_000_000, description="steps per compiled call [-]")
    loop: Literal["serial", "parallel", "auto"] = Field(
        "serial", description="the CPU loop: 'serial' (one thread, the default), 'parallel' (the per-step passes over "
        "threads, the same results bit for bit for any run.threads and run.chunk; they differ from the serial "
        "loop's by rounding; on 2 cores about 1.4 times as fast as the serial loop Brownian and 1.06-1.23 "
        "athermal from 4000 disks on, docs/performance.md), or 'auto' (parallel from 4000 disks and 2 threads "
        "on, where the scene allows it and run.near_list is not 'on'; the parallel loop refuses "
        f"{refused_text('parallel')}; in a sweep's local worker processes each "
        "takes its share of the cores. Its choice depends on the threads available, so its results can differ by "
        "rounding between machines and sweep worker counts: 'serial' or 'parallel' give the same bits everywhere)")
    threads: int | None = Field(None, ge=1, le=1024, description="threads of the parallel loop [-] "
                                "(default: all of Numba's, NUMBA_NUM_THREADS)")
    backend: Literal["cpu", "cuda"] = Field(
        "cpu", description="where the chunk loop runs: 'cpu' (Numba), or 'cuda' (a GPU through numba-cuda, "
        f"pip install \"rheosim[cuda]\"; it refuses {refused_text('cuda')}, and its large path "
        f"{refused_text('cuda_large')}; NUMBA_ENABLE_CUDASIM=1 runs it in the CUDA simulator). On 'cuda' a system of fewer than "
        "LARGE_MIN_N = 4096 disks runs in one thread block (ensembles of them fill the GPU), a larger one on "
        "the large path: each step over all disks with many blocks and a device cell list (docs/performance.md)")
    skin: float = Field(0.3, gt=0, le=2.0, description="Verlet skin [d]")
    max_overlap: float = Field(
        0.3, gt=0, lt=1.0, description="stop when an overlap (d_ij - r)/d_ij exceeds this [-]"
    )
    max_step: float = Field(0.5, gt=0, le=10.0, description="stop when one step moves a disk more than this relative to the flow (blow-up) [d]")
    progress: bool = Field(False, description="show a progress bar")
    checkpoint_every: int | None = Field(
        None, ge=1, description="write a resumable checkpoint every this many steps [-] (rheosim run: <out>.resume.npz; "
        "resume with --resume). The neighbour list is rebuilt at each multiple, so a resumed run is the "
        "uninterrupted one bit for bit; a run without it differs from one with it by rounding only")
    max_wall_days: float = Field(
        30.0, gt=0, description="refuse a run whose wall time, estimated after its first chunk from the measured "
        "steps/s, exceeds this many days [d] (a typo in run.steps or a time step far too small; raise it to confirm)")
    check_reach: bool | Literal["start", "budget"] = Field(
        "budget", description="the reach check: evaluate every potential on the pairs out to 1 d beyond its declared "
        "reach and stop if one has a non-zero force there (an underestimated Potential.reach silently changes the "
        "physics). 'budget' (default): on the start state, then again before a chunk once the run has spent 100 "
        "times the last check's time since it (at most 1 % of the wall time), each over at most 2000 disks; "
        "'start': on the start state only; true: before every chunk, over all disks (a debug option: a Python "
        "pass over the pairs); false: never")
    max_dt_stiffness: float = Field(
        0.3, gt=0, le=2.0,
        description="refuse a fixed time step with dt k/zeta above this [-] (k: the stiffest potential). "
        "Measured (docs/stability.md): a compressed packing goes unstable above 0.35, dense sheared "
        "runs are biased above about 0.3, a pair of mobile disks overshoots above 0.5; the default "
        "dt_fraction is 0.05. Raise it only for scenes known to tolerate it (an isolated spring)")
    sort: Literal["auto", "none", "cell", "hilbert"] = Field(
        "auto",
        description="spatial sorting of the disks at neighbour-list rebuilds, so that disks close in space are "
        "close in memory (the noise is keyed by each disk's permanent id and every output is in id order, so "
        "a sorted run agrees with an unsorted one to rounding): 'cell' row by row of cells, 'hilbert' along "
        "a Hilbert curve, 'none' never; 'auto': 'cell' from SORT_AUTO_MIN_N = 20000 disks on (measured in "
        "docs/performance.md) and always in the parallel loop (its force strips), 'none' below and with "
        f"{refused_text('sort')} (which an explicit sort refuses)")
    sort_every: int = Field(1, ge=1, le=1_000_000, description="sort at every sort_every-th neighbour-list "
                            "rebuild (the first one included) [-]")
    near_list: Literal["auto", "on", "off"] = Field(
        "auto",
        description="the near list (the same results bit for bit): the fixed one-stage CPU loops' steps where "
        "no pair observer samples read, instead of the whole Verlet list, the listed pairs within d_ij + reach "
        f"+ skin/3, refreshed by a displacement bound of its own. 'on': compiled in (refused for "
        f"{refused_text('near')} and run.backend = 'cuda'); 'off': never; 'auto': on without noise from NEAR_AUTO_MIN_N = 1000 disks on, where it was "
        "measured to pay for the seconds it adds to a cold compile (docs/performance.md), off otherwise")
    max_gap_closure: Annotated[float, Field(gt=0, le=1.0)] | Literal["auto", "off"] | None = Field(
        "auto",
        description="stop when a step closes the gap of a pair in range by more than this fraction of it, or "
        "opens it by more than this fraction of the new gap (g' > g/(1 - f), the mirror image in log g) (the "
        "adaptive_heun integrator retries the step smaller instead) [-]; 'auto': 0.5 when a potential is "
        "unbounded at contact (entropic_log), else off; 'off' or none: no check",
    )

    @model_validator(mode="after")
    def _check(self):
        if self.strain is not None and self.steps is not None:
            raise ValueError("give either run.strain or run.steps, not both")
        return self


class StiffnessSpec(_Frozen):
    """The rigid-limit rule k_n = kn_over_P * P, with P measured by short calibration runs.

    Starting from each potential's ``kn``, a run of ``equilibration_strain`` + ``strain``
    measures P; k_n is set to ``kn_over_P`` P (dt follows through integrator.dt_fraction) and
    the run repeated until k_n changes by less than ``tolerance`` (relative), at most
    ``max_iterations`` times. The result (k_n, P, iterations, converged) is recorded.
    """

    kn_over_P: float = Field(..., gt=1.0, le=1e9, description="target stiffness over pressure k_n/P [d^2]")
    tolerance: float = Field(0.05, gt=0, lt=1, description="convergence: relative change of k_n between calibrations [-]")
    max_iterations: int = Field(6, ge=1, le=50, description="most calibration runs [-]")
    strain: float = Field(0.5, gt=0, description="strain over which P is averaged in each calibration run [-]")
    equilibration_strain: float = Field(0.3, ge=0, description="strain discarded before each calibration average [-]")


def _union(kind: str):
    classes = list(components(kind).values())
    if not classes:
        raise SpecError(f"no {kind} components registered")
    if len(classes) == 1:
        return classes[0]
    return Annotated[Union[tuple(classes)], Field(discriminator="kind")]


@functools.lru_cache(maxsize=None)
def scene_model() -> type[BaseModel]:
    """The SceneSpec model, with component unions built from the registry."""
    potential = _union("potential")
    noise = _union("noise")
    boundary = _union("boundary")
    integrator = _union("integrator")
    observer = _union("observer")
    em = components("integrator")["euler_maruyama"]
    le = components("boundary")["lees_edwards"]
    stress = components("observer")[STRESS_OBSERVER]

    def _check(self):
        if not self.potentials:
            raise ValueError("potentials: give at least one pair potential")
        if self.noise is not None and self.system.kT <= 0:
            raise ValueError("noise needs system.kT > 0")
        shear = "system.Pe" if self.system.Pe is not None else "system.shear_rate"
        if self.system.gamma_dot == 0 and self.run.strain is not None:
            raise ValueError(f"run.strain needs a non-zero shear ({shear} = 0); give run.steps for an unsheared scene")
        if self.run.strain is None and self.run.steps is None:
            raise ValueError("give run.strain or run.steps")
        if self.stiffness is not None:
            if self.integrator.dt is not None:
                raise ValueError("stiffness: calibration sets dt through integrator.dt_fraction; remove integrator.dt")
            if not any(p.stiffness_field for p in self.potentials):
                raise ValueError("stiffness: no potential has a stiffness kn to calibrate")
            if self.system.gamma_dot == 0:
                raise ValueError(f"stiffness: calibration runs need a non-zero shear rate ({shear} = 0)")
        kinds = [o.kind for o in self.observers]
        if self.precision is not None:
            if STRESS_OBSERVER not in kinds:
                raise ValueError("precision: needs the stress observer in observers")
            if self.system.gamma_dot == 0 and self.precision.max_steps is None:
                raise ValueError(f"precision: an unsheared scene ({shear} = 0) needs precision.max_steps as its budget")
            if self.system.gamma_dot > 0 and self.precision.max_strain is None:
                raise ValueError(f"precision: a sheared scene ({shear} > 0) needs precision.max_strain as its budget")
        if len(set(kinds)) != len(kinds):
            raise ValueError(f"observers: each kind at most once, got {kinds}")
        return self

    model = create_model(
        "SceneSpec",
        __config__=STRICT,
        __doc__="A whole scene: system, components and run.",
        __validators__={"_check": model_validator(mode="after")(_check)},
        system=(SystemSpec, Field(..., description="the suspension")),
        potentials=(list[potential], Field(..., description="pair potentials, summed")),
        noise=(noise | None, Field(None, description="thermostat; absent: athermal")),
        boundary=(boundary, Field(default_factory=le, description="cell boundary")),
        integrator=(integrator, Field(default_factory=em, description="time stepping")),
        observers=(list[observer], Field(default_factory=lambda: [stress()], description="sampled quantities")),
        run=(RunSpec, Field(default_factory=RunSpec, description="run length and safety bounds")),
        stiffness=(StiffnessSpec | None, Field(None, description="set k_n as a multiple of the measured pressure "
                                                                  "(absent: each potential's kn as given)")),
        precision=(PrecisionSpec | None, Field(None, description="run the production on until an observable "
                                                                  "reaches a relative error (absent: run.strain/steps only)")),
    )
    return model


on_register(scene_model.cache_clear)  # a newly registered component joins the unions


def plain(data: Any) -> Any:
    """A copy of nested dicts/lists with NumPy scalars as Python ones and tuples as lists
    (what Python callers pass: np.arange values, tuples of observers); nothing else changes."""
    if isinstance(data, dict):
        return {k: plain(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [plain(v) for v in data]
    if type(data).__module__ == "numpy" and hasattr(data, "item") and getattr(data, "ndim", None) == 0:
        return data.item()
    return data


def validate(model: type[BaseModel], data: Any, title: str) -> BaseModel:
    """``model.model_validate(data)`` strictly, or SpecError: ``title`` and a line per offending field.

    NumPy scalars count as the Python numbers they hold; strings, booleans and NaN never do."""
    data = plain(data)
    try:
        return model.model_validate(data, strict=True)
    except ValidationError as err:
        lines = error_lines(err, data, model)
        raise SpecError(title + ":\n" + "\n".join(f"  {line}" for _, line in lines), lines) from None


def parse_scene(data: dict[str, Any] | BaseModel) -> BaseModel:
    """Validate a dict (as read from TOML) into a SceneSpec, or raise SpecError naming the fields."""
    model = scene_model()
    if isinstance(data, model):
        return data
    if isinstance(data, BaseModel):
        data = data.model_dump()
    if not isinstance(data, dict):
        raise SpecError(f"invalid scene spec: expected a table of sections, got {show(data)}")
    return validate(model, data, "invalid scene spec")


def read_toml(path: str | Path) -> dict[str, Any]:
    """The table of a TOML file, or SpecError naming the file and what is wrong with it."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from None
    except FileNotFoundError:
        raise SpecError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise SpecError(f"{path}: is a directory, not a TOML file") from None
    except UnicodeDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except OSError as err:
        raise SpecError(f"{path}: cannot be read: {err.strerror}") from None


def load_scene(path: str | Path) -> BaseModel:
    """Read and validate a TOML scene file."""
    return parse_scene(read_toml(path))


def scene_json(spec: BaseModel) -> str:
    """The full spec, defaults included, as JSON (stored with every output)."""
    return json.dumps(spec.model_dump(mode="json"), sort_keys=True)


def scene_schema() -> dict:
    """JSON schema of the scene, listing every registered component."""
    return scene_model().model_json_schema()
