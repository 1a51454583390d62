"""The kernels a frame calls right after its out-of-gamut fallback, in the signatures it calls them.

A first run that compiles the nearest fallback's kernel in a second process
(cache.precompile, fallback/nearest/compiled.py) reaches the fallback before
that process is done; while it waits, it compiles these three (~4 s of CPU,
otherwise compiled after the fallback, on the critical path): the drive
values' table look-up (lut/linearize.py), the scatter into the frame and
the on-object prediction (solve/kernels.py). A frame whose arguments
differ compiles its own signature on call, as without this.
"""

from __future__ import annotations

import numpy as np


def late_kernels() -> list[tuple]:
    """(dispatcher, signature) of the three kernels, from placeholders of the types frame.py passes."""
    import numba

    from colorstation.lut.linearize import uniform_table_lookup
    from colorstation.solve.kernels import predict_on_object, scatter_group

    rows, flags, values, mask = np.empty(1, np.int64), np.empty(1, np.bool_), np.empty(1), np.empty(1, np.uint8)
    xyz, xyz32, values32 = np.empty((1, 3)), np.empty((1, 3), np.float32), np.empty(1, np.float32)

    def types(*arguments):
        return tuple(numba.typeof(a) for a in arguments)

    return [
        (uniform_table_lookup, types(xyz, xyz, 0.0, 1.0)),
        (scatter_group, types(rows, xyz, flags, values, xyz32, mask, values32, xyz32, xyz32, 0, 0)),
        (predict_on_object, types(rows, rows, xyz, xyz, values, values, values, xyz32, values32)),
    ]
