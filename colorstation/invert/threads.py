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
