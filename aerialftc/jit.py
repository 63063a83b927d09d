"""Compilation settings shared by the functional core's compiled kernels (numba).

The per-particle equations (rotation matrices, Euler-rate maps, mixer, rotor wrench,
Newton-Euler, the sliding-mode controllers) are written once as numba kernels on scalars and
small arrays. The batched numpy functions the LeafSystems and the tests call loop those kernels
over the leading axes, and the fast tuning engine (:mod:`aerialftc.tuning.fast`) calls the same
kernels inside its compiled step loop — one implementation of each equation.

* ``error_model="numpy"``: a division by zero gives inf/NaN as in numpy (a diverging flight
  then ends with a status) instead of raising inside a kernel.
* ``cache=True``: compiled code is kept next to the sources (``__pycache__``), so only the first
  import on a machine compiles. Set ``NUMBA_CACHE_DIR`` where the package directory is read-only.
* ``fastmath`` is off: the kernels round as numpy does, so both engines agree to round-off.
"""

from __future__ import annotations

import numba

njit = numba.njit(cache=True, error_model="numpy")
"""Decorator for a compiled scalar or per-particle kernel."""


def vectorize(func):
    """Decorator for an elementwise law on floats: a numpy ufunc that broadcasts over any batch
    (lists and ints are cast to float), and a plain scalar call inside kernels."""
    n = func.__code__.co_argcount
    return numba.vectorize([f"f8({', '.join(['f8'] * n)})"], cache=True)(func)


def parallel_njit(func):
    """Decorator for a kernel that loops over particles with ``numba.prange`` (all cores)."""
    return numba.njit(cache=True, error_model="numpy", parallel=True)(func)


@njit
def cross_into(a, b, out):
    """Write a × b (3-vectors) into ``out`` (kernel); ``out`` must not alias ``a`` or ``b``."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


__all__ = ["cross_into", "njit", "parallel_njit", "vectorize"]
