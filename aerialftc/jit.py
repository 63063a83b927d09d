"""Compilation settings shared by the functional core's compiled kernels (numba).

The per-particle equations (rotation matrices, Euler-rate maps, mixer, rotor wrench,
Newton-Euler, the sliding-mode controllers) are written once as numba kernels on scalars and
small arrays. The batched numpy functions the LeafSystems and the tests call loop those kernels
over the leading axes, and the fast engine (:mod:`aerialftc.engine`) calls the same
kernels inside its compiled step loop — one implementation of each equation.

* ``error_model="numpy"``: a division by zero gives inf/NaN as in numpy (a diverging flight
  then ends with a status) instead of raising inside a kernel.
* ``cache=True``: compiled code is kept next to the sources (``__pycache__``), so only the first
  import on a machine compiles. Set ``NUMBA_CACHE_DIR`` where the package directory is read-only.
* ``fastmath`` is off: the kernels round as numpy does, so both engines agree to round-off.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

njit = numba.njit(cache=True, error_model="numpy")
"""Decorator for a compiled scalar or per-particle kernel."""

loop_njit = numba.njit(cache=True, error_model="numpy", _nrt=False)
"""Decorator for a kernel the fast engine's step loop calls every step or control instant:
compiled without numba's reference counting (NRT). Numba counts references to every array a
kernel receives, unpacks from a tuple or slices; its pruning pass removes the counts only in
leaf kernels, and each count left is a call and an atomic increment or decrement. The old step
loop's module had 495 increment and 1,112 decrement call sites, and perf put 45 % of a warm
``fly farm-coverage --engine fast`` on those two atomic instructions (issue 13); a kernel that
unpacks a tuple and calls a leaf twice cost 87 ns a call with the counts, 13 ns without. Such
a kernel must not allocate (numba refuses to compile it) and must not return an array to a
caller compiled with NRT (the caller would release a reference it never got); returning a
borrowed array to another ``loop_njit`` kernel is safe. It reads and writes the arrays it is
given, which outlive it."""


# Tasks a pool worker runs before it is replaced by a fresh process. pydrake 1.51 never frees a
# Python LeafSystem, nor the Diagram that holds one (measured here: an empty Python LeafSystem
# keeps ≈ 55 kB; every FTC diagram built, ≈ 2 MB), so a worker that builds a diagram per task
# grows without bound; a fresh worker every 200 tasks caps that at ≈ 0.4 GB for ≈ 1 % more
# start-up time (a worker starts in a few seconds; a Drake evaluation takes seconds).
TASKS_PER_WORKER = 200


def process_pool(workers: int, max_tasks_per_child: int | None = TASKS_PER_WORKER):
    """A ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes started by
    *spawn*: a forked child of a process whose numba kernels already run OpenMP threads (the
    fast engine's ``prange``) is killed by GNU OpenMP ("fork() called from a process already
    using GNU OpenMP"), which broke ``study envelope --workers 2`` after a fast-engine flight.
    Each worker is replaced after ``max_tasks_per_child`` tasks (:data:`TASKS_PER_WORKER`; None:
    never), which bounds what pydrake's never-freed diagrams hold; a worker is spawned whenever
    fewer than ``workers`` run (:func:`_replacing_pool_class`: CPython's own replacement hangs
    with a backlog)."""
    import multiprocessing as mp

    return _replacing_pool_class()(workers, mp_context=mp.get_context("spawn"),
                                   max_tasks_per_child=max_tasks_per_child)  # fmt: skip


@functools.cache
def _replacing_pool_class():
    """``ProcessPoolExecutor`` whose ``_adjust_process_count`` spawns workers while fewer than
    ``max_workers`` run. CPython 3.11's (gh-115634, fixed upstream only in 3.13/3.14) returns
    early when its idle-worker semaphore holds a token, and that semaphore counts completions,
    not idle workers: with more tasks queued than ``workers × max_tasks_per_child`` (``map``
    over a whole study) a worker that exits at its limit is not replaced, and once every worker
    has exited the pool waits forever with no process left. Measured here: ``aerialftc report
    --workers 2`` hung in its envelope part (1,280 flights, 200 tasks a worker), no worker
    left, 0 % CPU for 20 min. The pool now starts all its workers at the first submit (no
    on-demand spawning; every user of it keeps them busy)."""
    from concurrent.futures import ProcessPoolExecutor

    class ReplacingProcessPool(ProcessPoolExecutor):
        def _adjust_process_count(self):
            while len(self._processes) < self._max_workers:
                self._spawn_process()

    return ReplacingProcessPool


def vectorize(func):
    """Decorator for an elementwise law on floats: a numpy ufunc that broadcasts over any batch
    (lists and ints are cast to float), and a plain scalar call inside kernels."""
    n = func.__code__.co_argcount
    return numba.vectorize([f"f8({', '.join(['f8'] * n)})"], cache=True)(func)


def parallel_njit(func):
    """Decorator for a kernel that loops over particles with ``numba.prange`` (all cores)."""
    return numba.njit(cache=True, error_model="numpy", parallel=True)(func)


@loop_njit
def cross_into(a, b, out):
    """Write a × b (3-vectors) into ``out`` (kernel); ``out`` must not alias ``a`` or ``b``."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@loop_njit
def cholesky_solve_into(A, b):
    """Solve A x = b in place for a symmetric positive-definite A (n, n) (kernel): A is
    overwritten by its Cholesky factor (lower triangle), b by x. No allocation; a matrix that is
    not positive definite gives NaN (a diverging flight then ends with a status)."""
    n = A.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        d = np.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= A[i, k] * A[j, k]
            A[i, j] = v / d
    for i in range(n):  # L y = b
        v = b[i]
        for k in range(i):
            v -= A[i, k] * b[k]
        b[i] = v / A[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        v = b[i]
        for k in range(i + 1, n):
            v -= A[k, i] * b[k]
        b[i] = v / A[i, i]


def batch_rows(*arrays, widths, names=None, lead=()):
    """The batched side of a kernel: broadcast the leading (batch) axes of ``arrays`` (each
    (..., k_i)) and give each as C-contiguous float rows (n, k_i), with the leading shape.

    A compiled kernel does not bounds-check: a row shorter than the kernel expects makes it read
    neighbouring memory. So ``widths`` is required, one entry per array: the last axis k_i the
    kernel reads (``None`` only where no kernel indexes the rows, e.g. a concatenation). A wrong
    one, or batch axes that do not broadcast, is a one-line ValueError naming the argument
    (``names``, default "argument 1", …). ``lead`` is a further leading shape to broadcast to
    (e.g. of a batched gain array).
    """
    if len(widths) != len(arrays):
        raise TypeError(f"batch_rows: {len(arrays)} arrays but {len(widths)} widths")
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    for i, (a, k) in enumerate(zip(arrays, widths, strict=True)):
        if a.ndim == 0 or (k is not None and a.shape[-1] != k):
            name = names[i] if names else f"argument {i + 1}"
            want = f"a last axis of {k}" if k is not None else "at least one axis"
            raise ValueError(f"{name} must have {want}, got shape {a.shape}")
    leads = {a.shape[:-1] for a in arrays}
    if len(leads) == 1 and not lead:  # the per-step path: nothing to broadcast
        lead = leads.pop()
        return [np.ascontiguousarray(a.reshape(-1, a.shape[-1])) for a in arrays], lead
    try:
        lead = np.broadcast_shapes(tuple(lead), *leads)
    except ValueError:
        shapes = ", ".join(
            f"{names[i] if names else f'argument {i + 1}'} {a.shape}" for i, a in enumerate(arrays)
        )
        extra = f" and a batch of {tuple(lead)}" if lead else ""
        raise ValueError(f"batch axes do not broadcast: {shapes}{extra}") from None
    rows = []
    for a in arrays:
        if a.shape[:-1] != lead:
            a = np.broadcast_to(a, lead + a.shape[-1:])
        rows.append(np.ascontiguousarray(a.reshape(-1, a.shape[-1])))
    return rows, lead


__all__ = ["batch_rows", "cholesky_solve_into", "cross_into", "njit", "parallel_njit", "vectorize"]
