"""Figure recipes: one module per figure of Trulsson et al., EPL 2015 (fig1 ... fig6).

Run them with ``rheosim recipe list`` and ``rheosim recipe fig4 --quick --out fig4.zarr``, or
from Python with :func:`rheosim.sweeps.recipe_runner.run_recipe`. Each module declares its three modes
(``full``: the paper's parameters; ``quick``: minutes on a laptop; ``smoke``: seconds, for CI),
its sweeps, its analysis, its table of fitted numbers and its plot. See docs/figures.md.
"""
