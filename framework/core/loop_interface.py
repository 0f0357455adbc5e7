"""The interface between the generated step loop and what runs inside it: the fields of the
loop's ``box`` array by name, and the stop codes (``status``) with their messages and the
components that may raise each.

Every loop (serial, near list, parallel, adaptive, GPU one-block and GPU large) and every
fragment reads and writes the box and the status through these names; the generated text holds
the indices and codes they stand for, so that the text (and the numbers) are those of the
table. The plugin guide's tables are generated from here (:func:`box_table`, :func:`stop_table`).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class Box(IntEnum):
    """Index of each field of the loop's ``box`` (float64 array of ``len(Box)``; one row per
    system on the GPU). Fields kept between chunks; the loop unpacks them into locals of the
    same names at the start of a chunk and writes back those it changes at its end."""

    Lx = 0             # cell width [d]
    Ly = 1             # cell height, or the gap between the walls [d]
    off = 2            # Lees-Edwards image offset of the top image [d]
    strain = 3         # accumulated shear strain [-]
    band_half = 4      # half height of the band the stress is averaged over [d]
    V = 5              # wall speed gdot Ly / 2 [d/time]
    strain_build = 6   # strain at the last neighbour-list build [-]
    p_wall = 7         # imposed normal stress on each wall [E/d^2] (pressure_walls; else 0)
    zeta_wall = 8      # drag of each wall in y [force time/length] (pressure_walls; else 0)


BOX_UNITS = {"Lx": "d", "Ly": "d", "off": "d", "strain": "-", "band_half": "d", "V": "d/time",
             "strain_build": "-", "p_wall": "E/d^2", "zeta_wall": "force time/length"}
BOX_MEANING = {
    "Lx": "cell width", "Ly": "cell height, or the gap between the walls",
    "off": "Lees-Edwards image offset of the top image", "strain": "accumulated shear strain",
    "band_half": "half height of the band the stress is averaged over", "V": "wall speed gdot Ly / 2",
    "strain_build": "strain at the last neighbour-list build",
    "p_wall": "imposed normal stress on each wall (pressure_walls; else 0)",
    "zeta_wall": "drag of each wall in y (pressure_walls; else 0)"}


def new_box(**fields: float) -> np.ndarray:
    """A box array with the named fields set (every field must be given)."""
    missing = [f.name for f in Box if f.name not in fields]
    unknown = sorted(set(fields) - {f.name for f in Box})
    if missing or unknown:
        raise ValueError(f"new_box: missing {missing}, unknown {unknown}")
    out = np.empty(len(Box))
    for f in Box:
        out[f] = float(fields[f.name])
    return out


def box_ref(name: str, row: str = "", array: str = "box") -> str:
    """The loop text of one box field: ``box[3]`` (``row``: the system's row on the GPU, ``box[s, 3]``)."""
    index = int(Box[name])
    return f"{array}[{row}, {index}]" if row else f"{array}[{index}]"


def box_loads(*names: str, row: str = "", array: str = "box") -> str:
    """Lines ``name = box[i]`` that unpack the named fields into loop locals."""
    return "\n".join(f"{name} = {box_ref(name, row, array)}" for name in names)


def box_stores(*names: str, row: str = "", array: str = "box") -> str:
    """Lines ``box[i] = name`` that write the named loop locals back."""
    return "\n".join(f"{box_ref(name, row, array)} = {name}" for name in names)


class Stop(IntEnum):
    """The loop's ``status``: 0 runs on; 1 asks the driver for a larger list and goes on; the
    others stop the run with the message of :data:`STOPS` and the last good state kept."""

    OK = 0
    LIST_FULL = 1         # a neighbour list overflowed: the driver grows it, rebuilt at the next step
    BLOW_UP = 2           # a step moved a disk too far (or NaN)
    OVERLAP = 3           # an overlap beyond run.max_overlap
    ESCAPE = 4            # a mobile disk escaped through a wall
    PREDICTOR_SKIN = 5    # a predictor moved a disk by half the skin: one list cannot serve both stages
    GAP = 6               # the gap check (run.max_gap_closure)
    ADAPTIVE_MIN_DT = 7   # an adaptive step rejected at its smallest size
    COLLISIONS = 8        # the collision step of a hard-core integrator left an overlap


@dataclass(frozen=True)
class StopInfo:
    raised_by: str   # who sets the code in the loop
    summary: str     # what happened, in a few words
    message: str     # the message, filled by rheosim.runtime.stops.status_details


STOPS: dict[Stop, StopInfo] = {
    Stop.LIST_FULL: StopInfo("framework: list rebuild (CPU and GPU)",
                             "a neighbour list overflowed (not a stop: the list grows)",
                             "the neighbour list is full (not a stop)"),
    Stop.BLOW_UP: StopInfo(
        "framework: the move; boundary: pressure_walls' wall step", "a step moved a disk too far, or NaN",
        "a step moved a disk by more than run.max_step = {max_step} d relative to the flow (or produced NaN): "
        "the time step is too large for the forces; {lower_dt}{or_kn}"),
    Stop.OVERLAP: StopInfo(
        "framework: the force pass, and each attempt of the sub-stepping loop", "an overlap beyond run.max_overlap",
        "an overlap (d_ij - r)/d_ij exceeded run.max_overlap = {max_overlap}: the contacts are too soft "
        "for this pressure (raise k_n) or the time step too large ({lower_dt})"),
    Stop.ESCAPE: StopInfo(
        "boundary: walls, pressure_walls", "a mobile disk escaped through a wall",
        "a mobile disk escaped through a wall: raise boundaries.walls.wall_layer or lower the time step"),
    Stop.PREDICTOR_SKIN: StopInfo(
        "framework: two-stage step", "a predictor moved a disk by half the skin",
        "a predictor step moved a disk by about half the Verlet skin or more (or produced NaN), so one "
        "neighbour list cannot serve both force evaluations of the step: raise run.skin (now {skin}) or {lower_dt}"),
    Stop.GAP: StopInfo(
        "framework: gap check (fixed-step loops)", "a step changed a gap by more than run.max_gap_closure",
        "a step {change} of the pair ({i}, {j}) from {g:.3g} d to {g2:.3g} d, by {c:.0%} of {which}: more than "
        "run.max_gap_closure = {f}; the largest dt that keeps the change under that fraction is about "
        "{dt_ok:.3g} (now dt = {dt:.3g}; {scaling}): lower integrator.dt (or dt_fraction), or use the "
        "adaptive_heun integrator, which retries such a step smaller"),
    Stop.ADAPTIVE_MIN_DT: StopInfo(
        "framework: the sub-stepping loop (adaptive integrators)", "an adaptive step was rejected at integrator.dt_min",
        "an adaptive step was rejected at its smallest size integrator.dt_min = {dt_min:.3g} (error estimate "
        "{err:.3g} d against integrator.tolerance = {tol:.3g} d): the forces are too stiff or singular there "
        "(an overlap under a potential unbounded at contact?); lower integrator.dt_min or raise the tolerance"),
    Stop.COLLISIONS: StopInfo(
        "framework: the collision step (hard-core integrators)",
        "the collision step left an overlap after integrator.max_sweeps sweeps",
        "the collision step {what} (tolerance {tol:.3g} d_ij): one step crowds the disks more than the sweeps "
        "undo; {lower_dt}, or raise integrator.max_sweeps (or run.skin)"),
}

FATAL = tuple(int(s) for s in Stop if s not in (Stop.OK, Stop.LIST_FULL))


def set_status(stop: Stop) -> str:
    """The loop text that sets ``status`` to ``stop``."""
    return f"status = {int(stop)}"


def box_table() -> str:
    """The plugin guide's table of the box fields (markdown)."""
    rows = ["| field | index | meaning | units |", "|---|---|---|---|"]
    rows += [f"| `{f.name}` | {int(f)} | {BOX_MEANING[f.name]} | {BOX_UNITS[f.name]} |" for f in Box]
    return "\n".join(rows)


def stop_table() -> str:
    """The plugin guide's table of the stop codes (markdown)."""
    rows = ["| code | name | raised by | what happened |", "|---|---|---|---|"]
    for s in Stop:
        if s == Stop.OK:
            continue
        info = STOPS[s]
        rows.append(f"| {int(s)} | `Stop.{s.name}` | {info.raised_by} | {info.summary} |")
    return "\n".join(rows)


# an adaptive integrator's error_code (rheosim.compose.substep_loop runs it): Heun-Euler's local
# error of one disk, the squared distance between the two moves [d^2]
DIFFERENCE_ERROR = "ex = ddx - px\ney = ddy - py\ne2 = ex * ex + ey * ey"
