"""How many threads this thread's parallel kernels use, for the length of a block.

Small jobs (a preview, a moving split, a pose score, the interreflection's
fixed point) run faster on one thread on a busy machine: waking and joining
numba's (and BLAS's) threads costs more than they share.
"""

from __future__ import annotations

from contextlib import contextmanager
from functools import lru_cache


@contextmanager
def kernel_threads(count: int | None, blas: bool = False):
    """Run the block with at most ``count`` numba threads (None: as set), and as many BLAS
    threads with ``blas``. numba's count is per calling thread, so other threads keep theirs."""
    if count is None:
        yield
        return
    import numba  # here, not at import: the app imports this module before it needs numba

    before = numba.get_num_threads()
    numba.set_num_threads(min(count, before))
    try:
        if blas:
            with _blas().limit(limits=count, user_api="blas"):
                yield
        else:
            yield
    finally:
        numba.set_num_threads(before)


@lru_cache(maxsize=1)
def _blas():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def serial_build(py_func, **options):
    """A serial ``numba.njit(cache=True, **options)`` build of a parallel kernel's Python function ``py_func``.

    numba's cache names a kernel's files after its function's qualified name
    and keys the entries by bytecode and signature, not by ``parallel``: two
    builds of one function share one entry, and a later process loads the
    one saved last for both (the "serial" build of a small fill ran the
    parallel code, or the parallel kernel the serial one). The serial build
    compiles a copy of the function named ``<name>_serial``, cached apart.
    """
    import types

    import numba

    serial = types.FunctionType(
        py_func.__code__, py_func.__globals__, py_func.__name__ + "_serial", py_func.__defaults__, py_func.__closure__
    )
    serial.__qualname__ = py_func.__qualname__ + "_serial"
    serial.__module__ = py_func.__module__
    serial.__doc__ = py_func.__doc__
    return numba.njit(cache=True, **options)(serial)
