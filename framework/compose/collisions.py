"""The collision step of a hard-core integrator (``Integrator.collisions``): after every step's
move, the overlaps the move made are removed, and the displacements that removed them are the
collisional forces the observers see.

The framework owns the pass (declared interface, see :class:`rheosim.core.components.Integrator`):
Gauss-Seidel sweeps over the listed pairs, in list order (after the first, only the pairs with a
disk moved since the sweep before: the same pushes as full sweeps, at a fraction of the cost), each
overlapping pair (r < d_ij) moved
apart along its line of centres by the integrator's ``resolve_code``, until a sweep finds no
overlap beyond ``tolerance`` d_ij (then each pair is within that of contact) or ``max_sweeps``
have run (then the step stops: status :attr:`Stop.COLLISIONS`). Wall disks do not move in it.
The integrator brings only the rule of one pair: from the overlap ``ov`` = d_ij - r and the
mobilities ``izi``, ``izj`` (1/zeta; 0 for a wall disk) it sets ``si`` and ``sj``, the moves of
i and of j apart [d].

The stress: a pair separated by s = si + sj in a step of length dt has felt the force
F = s / ((izi + izj) dt) along its line of centres (the constant force that makes that
separation in dt, shared by the two mobilities), so on sample steps the observers' pair
fragments run for each pair that collided with ``f`` = F, at the pair's separation after the
step: the particle-borne stress of the hard core (Heyes & Melrose, J. Non-Newt. Fluid Mech. 46,
1 (1993); Foss & Brady, J. Rheol. 44, 629 (2000)). Counted in ``col_i``: the pairs pushed, the
sweeps, the largest number of sweeps one step took, the steps.
"""
from __future__ import annotations

from rheosim.core.loop_interface import Stop, set_status
from rheosim.core.rng import pair_exponential
from rheosim.core.loop_pieces import list_adoption, skin_covers
from rheosim.compose.names import must_set_fragment
from rheosim.core.source_text import indent

# the collision step's loop arguments: col_par = [tolerance, max_sweeps, the overlap left by a
# step that stopped], col_i = [pairs pushed, sweeps, most sweeps in a step, steps, list rebuilds
# inside a step],
# imp = each listed pair's separation made in the step [d] (bound by rheosim.compose.collision_state)
COLLISION_ARGS = ("col_par", "col_i", "imp")
# list rebuilds inside one step before the step stops (the pushes outrun the skin: raise run.skin)
MAX_STEP_REBUILDS = 8


def resolve_fragment(integrator) -> str:
    """The integrator's ``resolve_code``, checked: it reads only its slot's names and sets si and sj."""
    return must_set_fragment(integrator, "resolve_code",
                             {"si": "the move of disk i apart along the line of centres [d]",
                              "sj": "the move of disk j apart along the line of centres [d]"},
                             "rheosim.compose.collisions")


def push_code(resolve: str, sweep: str) -> str:
    """One pair parted: the integrator's resolve_code sets si, sj from ov; i and j move apart along
    their line of centres (positions and list displacements), the separation is kept in imp[k]
    (the stress), and both disks are marked moved in ``sweep``."""
    return f"""{resolve}
ex = dx / r
ey = dy / r
pos[i, 0] += si * ex
pos[i, 1] += si * ey
delta[i, 0] += si * ex
delta[i, 1] += si * ey
pos[j, 0] -= sj * ex
pos[j, 1] -= sj * ey
delta[j, 0] -= sj * ex
delta[j, 1] -= sj * ey
imp[k] += si + sj
pushes += 1
moved[i] = {sweep}
moved[j] = {sweep}"""


def crossing_fragment(integrator) -> str:
    """The integrator's ``crossing_code``, checked: it reads only its slot's names and sets ov."""
    return must_set_fragment(integrator, "crossing_code", {"ov": "the separation the pair needs [d]"},
                             "rheosim.compose.collisions")


# the arguments the first sweep's crossing rule adds to collide (positions and image offset at the
# step's start, whether this call is the step's first, the noise that sets each pair's diffusivity)
CROSSING_ARGS = ["pos0", "off0", "first", "noise_key", "step", "noise_amp", "sz"]


def _crossing_sweep(plan, resolve: str, crossing: str) -> str:
    """The first sweep with a crossing rule: every listed pair, its gaps at the step's start (pos0,
    off0) and now, the rule's separation shared by resolve_code (see Integrator.crossing_code)."""
    return f"""
for i in range(n):
    izi = iz_all[i] if i < n_mobile else 0.0
    vi = sz[i] * sz[i] if i < n_mobile else 0.0
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        izj = iz_all[j] if j < n_mobile else 0.0
        if izi + izj <= 0.0:
            continue
        dx, dy = {plan.mi}(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], Lx, Ly, off)
        dij = 0.5 * (diam[i] + diam[j])
        r = math.sqrt(dx * dx + dy * dy)
        h1 = r - dij
        if h1 < 0.0:
            if -h1 > worst * dij:
                worst = -h1 / dij
            moved[i] = 1  # the plain sweeps check it again, whatever the rule made of it
            moved[j] = 1
        dx0, dy0 = {plan.mi}(pos0[i, 0] - pos0[j, 0], pos0[i, 1] - pos0[j, 1], Lx, Ly, off0)
        h0 = math.sqrt(dx0 * dx0 + dy0 * dy0) - dij
        drel_dt = 0.5 * noise_amp * noise_amp * (vi + (sz[j] * sz[j] if j < n_mobile else 0.0))
        if not (h1 < 0.0 or h0 * h1 < 40.0 * drel_dt):
            continue
        e1 = {plan.use(pair_exponential, "pair_exponential")}(noise_key, step, {plan.disk_index("i")}, {plan.disk_index("j")}) if drel_dt > 0.0 else 0.0
{indent(crossing, 2)}
        if ov > 0.0:
{indent(push_code(resolve, "1"), 3)}
"""


def collision_source(plan, obs, resolve: str, crossing: str = "") -> str:
    """The loop module's ``collide``: the sweeps (the first with the integrator's crossing rule,
    if it has one), the wrap and list bookkeeping of the moved disks, and the observers' pair
    fragments for the pairs that collided (on sample steps)."""
    accs = obs.all_accs
    acc_init = "\n".join(f"{a} = 0.0" for a in accs)
    ret = ", ".join(["worst", "sweeps", "maxd2"] + accs)
    args = ", ".join(["pos", "diam", "start", "nbr", "iz_all", "n_mobile", "Lx", "Ly", "off", "delta", "maxd2",
                      "dt", "band_half", "reach", "col_par", "col_i", "imp"] + obs.samp_args
                     + (CROSSING_ARGS + (["ids"] if plan.sorted else []) if crossing else []))
    # with a crossing rule a pair may end apart: its force acts at contact, so the lever arm
    # (dx, dy) is the contact vector d_ij e; r stays the pair's separation (a contacts count reads it)
    at_contact = "\n                dx *= dij / r\n                dy *= dij / r" if crossing else ""
    sampled = [f"samp{k}" for k, _ in obs.pair_blocks]
    stress = ""
    if sampled:
        stress = f"""
if {' or '.join(sampled)}:
    for i in range(n):
        yi = pos[i, 1]
        izi = iz_all[i] if i < n_mobile else 0.0
        for k in range(start[i], start[i + 1]):
            if imp[k] > 0.0:
                j = nbr[k]
                dx, dy = {plan.mi}(pos[i, 0] - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
                dij = 0.5 * (diam[i] + diam[j])
                r = math.sqrt(dx * dx + dy * dy)
                izj = iz_all[j] if j < n_mobile else 0.0
                f = imp[k] / ((izi + izj) * dt)
                fx = f * dx / r
                fy = f * dy / r{at_contact}
{indent(obs.pair_obs, 4)}
"""
    first_sweep, settled_init, settled_test = "", "", ""
    if crossing:
        settled_init, settled_test = "\n    settled = False", "not settled and "
        first_sweep = f"""
    if first:
        worst = 0.0
        sweeps = 1
{indent(_crossing_sweep(plan, resolve, crossing), 2)}
        # no pair touched and none overlaps: the plain sweeps are not needed
        settled = pushes == 0 and worst <= tol"""
    return f"""
@njit(cache=True)
def collide({args}):
    n = pos.shape[0]
    for k in range(start[n]):
        imp[k] = 0.0
    tol = col_par[0]
    max_sweeps = int(col_par[1])
    sweeps = 0
    pushes = 0
    worst = math.inf
    # moved[i]: the last sweep that moved disk i. A pair neither of whose disks has moved since
    # the sweep before this one was found apart at its last check and still is: skipped, which
    # leaves the sweeps' pushes exactly those of full sweeps
    moved = np.zeros(n, dtype=np.int64){settled_init}{first_sweep}
    while {settled_test}sweeps < max_sweeps:
        worst = 0.0
        sweeps += 1
        recent = sweeps - 1
        for i in range(n):
            izi = iz_all[i] if i < n_mobile else 0.0
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                if moved[i] < recent and moved[j] < recent:
                    continue
                dx, dy = {plan.mi}(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], Lx, Ly, off)
                dij = 0.5 * (diam[i] + diam[j])
                r2 = dx * dx + dy * dy
                if r2 < dij * dij:
                    izj = iz_all[j] if j < n_mobile else 0.0
                    if izi + izj > 0.0:
                        r = math.sqrt(r2)
                        ov = dij - r
                        if ov > worst * dij:
                            worst = ov / dij
{indent(push_code(resolve, "sweeps"), 6)}
        if worst <= tol:
            break
    col_i[0] += pushes
    col_i[1] += sweeps
    if sweeps > col_i[2]:
        col_i[2] = sweeps
    # the moved disks back in the cell (at the offset of t + dt), and the list's largest displacement
    for i in range(n_mobile):
        x, y = {plan.wrap}(pos[i, 0], pos[i, 1], Lx, Ly, off)
        pos[i, 0] = x
        pos[i, 1] = y
        d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
        if d2 > maxd2:
            maxd2 = d2
{indent(acc_init, 1)}
{indent(stress, 1)}
    return ({ret},)
"""


def collision_call(plan, obs, builder: str) -> str:
    """The step loop's collision step, after the move (and the walls'). If the moves and pushes
    could have brought a pair the list does not hold into contact (the skin criterion at t + dt),
    the list is rebuilt there and the sweeps run again (their forces added to the first's). A step
    it cannot resolve stops (status 8: col_par[2] the overlap left; -1: the list was full; -2: the
    list was rebuilt MAX_STEP_REBUILDS times in the step and still did not cover the pushes)."""
    base = ["pos", "diam", "start", "nbr", "iz_all", "n_mobile", "Lx", "Ly", "off_next", "delta", "maxd2",
            "dt", "band_half", "reach", "col_par", "col_i", "imp"] + obs.samp_args
    # with a crossing rule: the step's start (pos0 at the offset off), and only the first call crosses
    cross = (lambda first: ["pos0", "off", first, "noise_key", "step", "noise_amp", "sz"]
             + (["ids"] if plan.sorted else [])) if plan.crossing else (lambda first: [])
    args = ", ".join(base + cross("True"))
    args2 = ", ".join(base + cross("False"))
    summed = ", ".join(["cres2[0]", "cres2[1]", "cres2[2]"]
                       + [f"cres[{3 + q}] + cres2[{3 + q}]" for q in range(len(obs.all_accs))])
    return f"""
cres = collide({args})
col_i[3] += 1
maxd2 = cres[2]
if not (cres[0] <= col_par[0]):
    col_par[2] = cres[0]
    {set_status(Stop.COLLISIONS)}
    break
rebuilt = 0
while not ({skin_covers("maxd2", "strain + gdot * dt")}):
    # an unlisted pair may touch: the list rebuilt at t + dt, the sweeps again (until it covers)
    if rebuilt == MAX_STEP_REBUILDS:
        col_par[2] = -2.0
        {set_status(Stop.COLLISIONS)}
        break
    rebuilt += 1
    count = {builder}
    nl[2] += 1
    col_i[4] += 1
    if count > nbr.size:
        col_par[2] = -1.0
        {set_status(Stop.COLLISIONS)}
        break
{indent(list_adoption(plan.scratch_cols, "strain + gdot * dt"), 1)}
    maxd2 = 0.0
    cres2 = collide({args2})
    if not (cres2[0] <= col_par[0]):
        col_par[2] = cres2[0]
        {set_status(Stop.COLLISIONS)}
        break
    cres = ({summed},)
    maxd2 = cres[2]
if status != 0:
    break
"""
