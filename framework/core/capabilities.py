"""Which loop modes accept which scene features: one declared table.

A scene's features come from what its components declare (an adaptive integrator, two force
evaluations per step, walls, walls that move in y, a boundary not periodic in y, observers with
a particle fragment or kernels of their own) and from the run (the gap check); no branch names a
component. Each mode (the near list, the parallel loop, the spatial sort, the CUDA backend and
its large path, the adaptive integrators' loop and the hard-core integrators' collision step) lists the features it refuses, with the reason.
The refusals (``refusal``) and the RunSpec descriptions (``refused_text``) are generated from
:data:`REFUSES`.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Feature:
    """A property of a scene that some mode cannot run."""

    name: str
    text: str  # for the descriptions: "adaptive integrators"


FEATURES = {f.name: f for f in (
    Feature("adaptive", "adaptive integrators"),
    Feature("two_stage", "two-stage integrators"),
    Feature("collisions", "hard-core integrators (a collision step)"),
    Feature("walls", "walls"),
    Feature("moving_walls", "walls that move in y"),
    Feature("aperiodic_y", "boundaries not periodic in y"),
    Feature("foreign_images", "boundaries whose images the cell lists do not follow (cell_images = False)"),
    Feature("gap_check", "the gap check"),
    Feature("particle_observer", "observers with a particle fragment"),
    Feature("device_observer", "observers other than pair-and-finish ones (stress, contacts)"),
    Feature("pair_state", "observers whose pair fragment keeps per-disk state ({p}[i])"),
    Feature("explicit_sort", "an explicit run.sort"),
    Feature("parallel", "the parallel loop"),
    Feature("bonds", "bonded potentials (springs between disks 2k and 2k + 1)"),
)}

# mode -> feature -> why the mode refuses it ({who}: the component that brings it)
REFUSES: dict[str, dict[str, str]] = {
    "adaptive_loop": {
        "moving_walls": "{who} moves its walls in y, which needs a fixed-step integrator",
        "bonds": "{who} is bonded: the bonds are summed in the fixed-step loops' force passes only",
    },
    "collision_step": {
        "moving_walls": ("{who} moves its walls in y under the load of the force pass, which does not see the "
                         "collisions: a hard core under an imposed pressure is not built"),
        "bonds": "{who} is bonded: the collision step would part the bonded partners, which overlap freely",
    },
    "near": {
        "adaptive": "{who} is adaptive (its own loop retries steps; the near list serves fixed-step loops)",
        "two_stage": ("{who} takes two force passes a step (the second at the predicted positions, which the "
                      "near list's displacement bound does not cover)"),
        "moving_walls": ("{who} moves its walls in y (the near list's displacement bound does not cover a "
                         "changing gap)"),
        "gap_check": "the gap check (run.max_gap_closure) is on: its pass reads every listed pair at each step",
        "parallel": "the parallel loop (run.loop) has a pass of its own",
        "collisions": "{who} moves disks in its collision step, which the near list's displacement bound does not cover",
        "bonds": "{who} is bonded: the bonds are summed in the Verlet-list passes, not in the near list's",
    },
    "parallel": {
        "adaptive": "{who}: the parallel loop runs one-stage fixed-step integrators (euler_maruyama, leimkuhler_matthews)",
        "two_stage": "{who}: the parallel loop runs one-stage fixed-step integrators (euler_maruyama, leimkuhler_matthews)",
        "moving_walls": "{who}: the parallel loop does not move walls in y",
        "gap_check": "the gap check (run.max_gap_closure) is not in the parallel loop: set it 'off'",
        "particle_observer": "{who}: the parallel loop runs observers without a particle fragment",
        "pair_state": ("{who} keeps per-disk state in its pair fragment, indexed by the working order, which "
                       "the parallel loop's spatial sort permutes"),
        "foreign_images": ("{who} has images the cell lists do not follow (cell_images = False): its pairs are "
                           "found by testing all of them, which the threaded builds do not"),
        "collisions": "{who}: its collision step sweeps the pairs in order, which the parallel loop does not",
        "bonds": "{who} is bonded: the parallel loop's force pass has no bonds",
    },
    "sort": {
        "adaptive": ("{who} keeps per-disk noise between attempts that the sort does not permute; use "
                     "run.sort = 'none' (or 'auto', which leaves such scenes unsorted)"),
        "pair_state": ("{who} keeps per-disk state in its pair fragment, indexed by the working order, which "
                       "the sort permutes; use run.sort = 'none' (or 'auto', which leaves such scenes unsorted)"),
        "foreign_images": ("{who} has images the cell lists do not follow (cell_images = False), and the sort "
                           "orders the disks by those cells; use run.sort = 'none' (or 'auto')"),
        "bonds": ("{who} bonds disks 2k and 2k + 1 by their place in storage, which the sort permutes; use "
                  "run.sort = 'none' (or 'auto', which leaves such scenes unsorted)"),
    },
    "cuda": {
        "explicit_sort": ("{who}: the CUDA backend orders the disks itself (one block: in id order; the large "
                          "path: by cell at each list rebuild); use 'auto' or 'none'"),
        "adaptive": "{who}: the CUDA backend runs one-stage fixed-step integrators only",
        "collisions": "{who}: the CUDA backend has no collision step",
        "two_stage": "{who}: the CUDA backend runs one-stage fixed-step integrators only",
        "walls": "{who}: the CUDA backend runs boundaries without walls (lees_edwards)",
        "gap_check": ("the gap check (run.max_gap_closure) is not on the CUDA backend: set it 'off' or use an "
                      "integrator step small enough"),
        "device_observer": "{who}: the CUDA backend runs observers of pair and finish fragments only (stress, contacts)",
        "pair_state": ("{who} keeps per-disk state in its pair fragment ({{p}}[i]), which the CUDA backend's "
                       "kernels do not pass to observers: use run.backend = 'cpu'"),
        "bonds": "{who} is bonded: the CUDA backend's kernels have no bonds; use run.backend = 'cpu'",
    },
    "cuda_large": {
        "aperiodic_y": "{who}: the large path (one system of many disks) runs y-periodic boundaries only",
        "foreign_images": ("{who} has images the cell lists do not follow (cell_images = False): the large path "
                           "builds its list from cells"),
    },
}


# for the table: a feature that implies another (walls that move are walls), a mode that runs
# only what another accepts (the large path is part of the CUDA backend)
IMPLIES = {"moving_walls": "walls"}
INHERITS = {"cuda_large": "cuda"}


def refuses(mode: str, feature: str) -> bool:
    """Whether ``mode`` refuses ``feature`` (through an implied feature or the mode it runs within)."""
    modes = [mode] + ([INHERITS[mode]] if mode in INHERITS else [])
    names = [feature] + ([IMPLIES[feature]] if feature in IMPLIES else [])
    return any(n in REFUSES[m] for m in modes for n in names)


def _label(component) -> str:
    kind = getattr(component, "kind", type(component).__name__)
    return f"{getattr(component, 'component', 'component')} {kind!r}"


def features(integrator=None, boundary=None, observers=(), *, gap_check: bool = False, sort: str = "none",
             parallel: bool = False, potentials=()) -> dict[str, str]:
    """Feature name -> the component (label) or run setting that brings it, from the components'
    own declarations (Integrator.adaptive, force_evaluations; Boundary.walls(), moves_walls_y,
    periodic_y, cell_images; Observer.particle_code, kernels, keeps_rows, needs; Potential.bonded)."""
    out: dict[str, str] = {}
    for pot in potentials:
        if getattr(pot, "bonded", False):
            out.setdefault("bonds", _label(pot))
    if integrator is not None:
        if integrator.adaptive:
            out["adaptive"] = _label(integrator)
        elif integrator.force_evaluations == 2:
            out["two_stage"] = _label(integrator)
        if integrator.collisions:
            out["collisions"] = _label(integrator)
    if boundary is not None:
        if boundary.walls():
            out["walls"] = _label(boundary)
        if boundary.moves_walls_y:
            out["moving_walls"] = _label(boundary)
        if not boundary.periodic_y:
            out["aperiodic_y"] = _label(boundary)
        if not boundary.cell_images:
            out["foreign_images"] = _label(boundary)
    for obs in observers:
        if obs.particle_code.strip():
            out.setdefault("particle_observer", _label(obs))
        if obs.particle_code.strip() or obs.kernels or not obs.keeps_rows or obs.needs:
            out.setdefault("device_observer", _label(obs))
        if "{p}" in obs.pair_code:
            out.setdefault("pair_state", _label(obs))
    if gap_check:
        out["gap_check"] = "run.max_gap_closure"
    if sort not in ("auto", "none"):
        out["explicit_sort"] = f"run.sort = {sort!r}"
    if parallel:
        out["parallel"] = "run.loop"
    return out


def refusal(mode: str, found: dict[str, str]) -> str | None:
    """Why ``mode`` cannot run a scene with these features (the first refused, in table order), or None."""
    for feature, why in REFUSES[mode].items():
        if feature in found:
            return why.format(who=found[feature])
    return None


def refused_text(mode: str) -> str:
    """'adaptive integrators, two-stage integrators, ...': what ``mode`` refuses, for descriptions."""
    seen = []
    for feature in REFUSES[mode]:
        text = FEATURES[feature].text
        if text not in seen:
            seen.append(text)
    return ", ".join(seen)


def table_markdown() -> str:
    """The capability table (markdown): a row per feature, a column per mode ('-' refused)."""
    modes = list(REFUSES)
    rows = ["| feature | " + " | ".join(modes) + " |", "|---|" + "---|" * len(modes)]
    for name, f in FEATURES.items():
        rows.append(f"| {f.text} | " + " | ".join("refused" if refuses(m, name) else "yes" for m in modes) + " |")
    return "\n".join(rows)
