"""The noise of an adaptive loop's attempts: increments of one Brownian path, sampled lazily and
kept on a stack, so that a rejected attempt's noise is not forgotten (rejection sampling with
memory: C. Rackauckas and Q. Nie, Discrete Contin. Dyn. Syst. B 22, 2731 (2017)). The fresh draws
come from the scene's noise (its ``draw_into``), keyed by a persisted draw counter."""
from __future__ import annotations

from rheosim.core.source_text import indent


def adaptive_noise(draw_into) -> tuple[str, str]:
    """(take, restore): the noise of an attempt over [t, t + dt] into kicks0, and its undoing.

    The future of each disk's Brownian path is a stack of pieces (st_t: their durations, shared
    by all disks; st_w: the increments, per disk), the earliest on top (index depth - 1). An
    attempt takes whole pieces from the top while they fit, splits the next one at the
    attempt's end with a Brownian bridge (W(a) | W(L) ~ N(a W(L)/L, a (L - a)/L); the rest stays
    on the stack), or, once the stack is empty, draws a fresh increment (counter ``cnt``). A
    rejection puts every piece back, the bridged or fresh one included, so the path's values at
    every point already drawn are kept: the accepted increments are those of one Wiener process,
    whatever was rejected (rejection sampling with memory).
    """
    take = f"""
need = dt
ntaken = 0
pkind = 0
pfast = False
if depth == 0:
    cnt = ad_i[0]
    ad_i[0] = cnt + 1
    amp_d = noise_amp * math.sqrt(need)
{indent(draw_into("amp_d", "kicks0"), 1)}
    pkind = 2
    pfast = True
    piece_t = need
else:
    for i in range(n_mobile):
        kicks0[i, 0] = 0.0
        kicks0[i, 1] = 0.0
    eps_t = 1e-12 * dt
    while depth > 0 and need > eps_t:
        pl = st_t[depth - 1]
        if pl <= need + eps_t:
            for i in range(n_mobile):
                kicks0[i, 0] += st_w[depth - 1, i, 0]
                kicks0[i, 1] += st_w[depth - 1, i, 1]
            need -= pl
            depth -= 1
            ntaken += 1
        else:
            cnt = ad_i[0]
            ad_i[0] = cnt + 1
            amp_d = noise_amp * math.sqrt(need * (pl - need) / pl)
{indent(draw_into("amp_d", "tmpk"), 3)}
            wb = need / pl
            for i in range(n_mobile):
                bx = wb * st_w[depth - 1, i, 0] + tmpk[i, 0]
                by = wb * st_w[depth - 1, i, 1] + tmpk[i, 1]
                tmpk[i, 0] = bx
                tmpk[i, 1] = by
                st_w[depth - 1, i, 0] -= bx
                st_w[depth - 1, i, 1] -= by
                kicks0[i, 0] += bx
                kicks0[i, 1] += by
            st_t[depth - 1] = pl - need
            piece_t = need
            pkind = 1
            need = 0.0
    if need > eps_t:
        cnt = ad_i[0]
        ad_i[0] = cnt + 1
        amp_d = noise_amp * math.sqrt(need)
{indent(draw_into("amp_d", "tmpk"), 2)}
        for i in range(n_mobile):
            kicks0[i, 0] += tmpk[i, 0]
            kicks0[i, 1] += tmpk[i, 1]
        piece_t = need
        pkind = 2
"""
    restore = """
if pkind == 0:
    depth += ntaken
else:
    # the taken pieces lie untouched at [depth, depth + ntaken): shift them up by one and put
    # the bridged (or fresh) piece under them, above the bridged piece's remainder
    top = depth + ntaken
    if top + 1 > st_t.shape[0]:
        ncap = 2 * st_t.shape[0] + 8
        nst_t = np.empty(ncap)
        nst_w = np.empty((ncap, n_mobile, 2))
        for q in range(top):  # element by element: a slice copy would compile Numba's shape-error text
            nst_t[q] = st_t[q]
            for i in range(n_mobile):
                nst_w[q, i, 0] = st_w[q, i, 0]
                nst_w[q, i, 1] = st_w[q, i, 1]
        st_t = nst_t
        st_w = nst_w
    for q in range(top - 1, depth - 1, -1):
        st_t[q + 1] = st_t[q]
        for i in range(n_mobile):
            st_w[q + 1, i, 0] = st_w[q, i, 0]
            st_w[q + 1, i, 1] = st_w[q, i, 1]
    st_t[depth] = piece_t
    if pfast:
        for i in range(n_mobile):
            st_w[depth, i, 0] = kicks0[i, 0]
            st_w[depth, i, 1] = kicks0[i, 1]
    else:
        for i in range(n_mobile):
            st_w[depth, i, 0] = tmpk[i, 0]
            st_w[depth, i, 1] = tmpk[i, 1]
    depth = top + 1
"""
    return take, restore
