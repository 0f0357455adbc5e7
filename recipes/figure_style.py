"""The figures' look: the paper's symbols per system and phi, matplotlib without a display,
saving, legends, and masking for log axes."""
from __future__ import annotations

import numpy as np

# ----------------------------------------------------------------------------------- styles
# the paper's symbols: Brownian squares (orange 0.73, red 0.82), analogue triangles (turquoise
# 0.73 up, yellow 0.82 down), the rigid reference green circles
STYLE = {
    ("brownian", 0.73): dict(marker="s", color="tab:orange"),
    ("brownian", 0.82): dict(marker="s", color="tab:red"),
    ("analogue", 0.73): dict(marker="^", color="turquoise"),
    ("analogue", 0.82): dict(marker="v", color="gold"),
    ("rigid", None): dict(marker="o", color="tab:green"),
    ("rigid_pressure", None): dict(marker="D", color="darkgreen"),
}
SYSTEM_MARKER = {"brownian": "s", "analogue": "^", "rigid": "o", "rigid_pressure": "D"}


def style(system: str, phi: float | None, k: int = 0) -> dict:
    """Marker and colour of a (system, phi) series: the paper's where it has one."""
    for (s, ph), st in STYLE.items():
        if s == system and (ph is None or (phi is not None and abs(ph - phi) < 1e-9)):
            return dict(st)
    grey = str(0.25 + 0.5 * (k % 4) / 3)
    return dict(marker=SYSTEM_MARKER.get(system, "o"), color=grey)


def mpl():
    """matplotlib with the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


NO_POINTS = "no points yet"


def _drawable_on_log(ax) -> bool:
    """True when some line or marker of ``ax`` has a point that its log axes can show (finite, and
    positive along each log-scaled axis)."""
    xlog, ylog = ax.get_xscale() == "log", ax.get_yscale() == "log"
    pairs = [(np.asarray(ln.get_xdata(), dtype=float), np.asarray(ln.get_ydata(), dtype=float)) for ln in ax.get_lines()]
    for c in ax.collections:
        off = np.asarray(c.get_offsets(), dtype=float).reshape(-1, 2)
        pairs.append((off[:, 0], off[:, 1]))
    for x, y in pairs:
        ok = np.isfinite(x) & np.isfinite(y)
        if xlog:
            ok &= x > 0
        if ylog:
            ok &= y > 0
        if ok.any():
            return True
    return False


def save(fig, png) -> None:
    """Tidy the log axes (no minor-tick labels), lay out, write the PNG and close the figure. A log
    panel with nothing to show (a figure drawn from the pieces run so far) turns linear and says
    "no points yet", instead of failing the whole figure."""
    from matplotlib.ticker import NullFormatter

    plt = mpl()
    for ax in fig.axes:
        if "log" in (ax.get_xscale(), ax.get_yscale()) and not _drawable_on_log(ax):
            ax.set(xscale="linear", yscale="linear")
            ax.text(0.5, 0.5, NO_POINTS, transform=ax.transAxes, ha="center", va="center", color="grey")
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale == "log":
                axis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def legend(ax, **kw) -> None:
    """A legend if the axes have labelled artists (no warning on an empty panel)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


HARD_DISK_LABEL = "dot: hard disks, dt → 0 (else soft contacts, k_n = 10⁴ P)"


def hard_mask(hard, shape) -> np.ndarray:
    """True where a point is the hard-disk limit (``hard_disk`` = 1; NaN or 0: soft contacts)."""
    if hard is None:
        return np.zeros(shape, bool)
    return np.broadcast_to(np.asarray(hard, dtype=float) == 1.0, shape)


def mark_hard_disks(ax, x, y, hard, labelled: list) -> int:
    """A black dot inside each point that is the hard-disk dt -> 0 limit, so that a figure shows
    which of its Brownian points are hard disks and which soft contacts; the legend names it once
    per axes (``labelled`` collects the axes done). Returns the number of points marked."""
    y = np.asarray(y, dtype=float)
    h = hard_mask(hard, y.shape) & np.isfinite(y)
    if not h.any():
        return 0
    label = None if ax in labelled else HARD_DISK_LABEL
    labelled.append(ax)
    ax.plot(np.broadcast_to(np.asarray(x, dtype=float), y.shape)[h], y[h], ls="none", marker=".", ms=3.5,
            color="k", label=label, zorder=5)
    return int(h.sum())


def positive(v, e=None):
    """Values (and errors) with non-positive or NaN values masked: for log axes."""
    v = np.asarray(v, dtype=float)
    ok = np.isfinite(v) & (v > 0)
    if e is None:
        return np.where(ok, v, np.nan)
    return np.where(ok, v, np.nan), np.where(ok, np.asarray(e, dtype=float), np.nan)
