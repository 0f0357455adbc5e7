"""The default image rule of a boundary (``Boundary.image_shift``): the Lees-Edwards form."""
from __future__ import annotations

from numba import njit


@njit(cache=True)
def offset_image_shift(Lx, Ly, offset):
    """The image shift of a Lees-Edwards-form cell: the image across y = +Ly/2 sits ``offset`` further
    along x (Boundary.image_shift's default; for a cell not periodic in y it is never read)."""
    return offset
