"""OpenCL backend: a thin wrapper around ``invert.cl``.

``OpenCLInverter`` owns the context, queue and compiled program; the LUT
buffers are uploaded once per TetraLUT (kept in a weak-keyed cache, so they
go when the TetraLUT does) and the target/output buffers are reused while
the frame size stays the same: per frame only the targets move to the
device and the coordinates back. The kernel runs in double precision when
the device has ``cl_khr_fp64`` (PoCL's CPU device has) and in float
otherwise, with the float32 tolerances of ``tolerances.py``.
"""

from __future__ import annotations

import os
import weakref
from importlib.resources import files

import numpy as np

from colorstation.errors import InversionError
from colorstation.invert.binindex import N_FINE
from colorstation.invert.tetra import PACK, WALK, TetraLUT
from colorstation.invert.tolerances import TOL

RUN = 256
"""Consecutive targets per work-item (the previous-tetrahedron guess runs along them)."""


def _cl():
    try:
        import pyopencl
    except ImportError as exc:
        raise InversionError(
            f"the OpenCL backend needs pyopencl ({exc})", expected="pyopencl with a driver, e.g. pocl"
        ) from exc
    return pyopencl


def find_devices() -> list:
    """OpenCL devices found, GPUs first; empty when there is no platform or device."""
    cl = _cl()
    try:
        platforms = cl.get_platforms()
    except cl.Error:
        return []
    devices = [d for p in platforms for d in p.get_devices()]
    return sorted(devices, key=lambda d: not d.type & cl.device_type.GPU)


class OpenCLInverter:
    """Compiled inversion kernel on one OpenCL device.

    Parameters
    ----------
    device : pyopencl.Device, optional
        Default: the device named by ``PYOPENCL_CTX`` (pyopencl's convention,
        ``platform:device`` indices), else the first GPU, else the first device.
    precision : {"auto", "float64", "float32"}
        "auto" takes float64 when the device supports it.

    Raises
    ------
    InversionError
        No OpenCL device, or float64 asked of a device without cl_khr_fp64.
    """

    def __init__(self, device=None, precision: str = "auto"):
        cl = _cl()
        if device is None:
            device = _default_device(cl)
        has_fp64 = "cl_khr_fp64" in device.extensions
        if precision not in ("auto", "float64", "float32"):
            raise InversionError(f"unknown precision {precision!r}", expected="auto, float64 or float32")
        if precision == "float64" and not has_fp64:
            raise InversionError(
                f"OpenCL device {device.name!r} has no float64 (cl_khr_fp64)", expected="precision='float32' or 'auto'"
            )
        self.double = precision == "float64" or (precision == "auto" and has_fp64)
        self.dtype = np.float64 if self.double else np.float32
        self.eps = TOL.inside_float64 if self.double else TOL.inside_float32
        self.device = device
        self.context = cl.Context([device])
        self.queue = cl.CommandQueue(self.context)
        self.options = [
            "-D",
            f"REAL={'double' if self.double else 'float'}",
            "-D",
            f"RUN={RUN}",
            "-D",
            f"N_FINE={N_FINE}",
            "-D",
            f"PACK={PACK}",
            "-D",
            f"EPS={self.eps!r}",
            "-D",
            f"SHORTCUT={TOL.shortcut!r}",
            "-D",
            f"WALK={WALK}",
        ]
        source = files("colorstation.invert").joinpath("invert.cl").read_text()
        self.program = cl.Program(self.context, source).build(options=self.options)
        self.kernel = cl.Kernel(self.program, "invert_tetra")
        self._luts: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._frame: tuple[int, object, object, object] | None = None

    def _lut_buffers(self, tlut: TetraLUT) -> tuple:
        """Device copies of the TetraLUT's arrays, uploaded on first use."""
        bufs = self._luts.get(tlut)
        if bufs is None:
            cl = _cl()
            ix = tlut.index
            ro = cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR

            def up(a, dtype):
                return cl.Buffer(self.context, ro, hostbuf=np.ascontiguousarray(a, dtype=dtype))

            space = np.concatenate([ix.P.reshape(-1), ix.origin, ix.lo, ix.fine_scale])
            bufs = (
                up(tlut.packed, self.dtype),
                up(tlut.exclusive, np.uint8),
                up(space, self.dtype),
                up(ix.fine_to_bin, np.int32),
                np.int32(ix.shape[1]),
                np.int32(ix.shape[2]),
                up(ix.start, np.int32),
                up(ix.tetra, np.int32),
                up(tlut.neighbours, np.int32),
                up(tlut.node_bounds, self.dtype),
            )
            self._luts[tlut] = bufs
        return bufs

    def _frame_buffers(self, n: int) -> tuple:
        """Target and output buffers for n targets, reused while n stays the same."""
        if self._frame is None or self._frame[0] != n:
            cl = _cl()
            size = np.dtype(self.dtype).itemsize
            self._frame = (
                n,
                cl.Buffer(self.context, cl.mem_flags.READ_ONLY, max(1, 3 * n * size)),
                cl.Buffer(self.context, cl.mem_flags.WRITE_ONLY, max(1, 3 * n * size)),
                cl.Buffer(self.context, cl.mem_flags.WRITE_ONLY, max(1, 4 * n)),
            )
        return self._frame[1:]

    def invert(self, tlut: TetraLUT, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Invert on the device; same contract as ``invert``.

        Parameters
        ----------
        targets : (n, 3) float
            XYZ; sent as the kernel's REAL type.

        Returns
        -------
        coords : (n, 3) float64, NaN where not found
        tetra : (n,) int32, the chosen tetrahedron or −1
        """
        cl = _cl()
        n = targets.shape[0]
        coords = np.empty((n, 3), dtype=self.dtype)
        chosen = np.empty(n, dtype=np.int32)
        if n == 0:
            return coords.astype(np.float64), chosen
        lut = self._lut_buffers(tlut)
        t_buf, c_buf, f_buf = self._frame_buffers(n)
        cl.enqueue_copy(self.queue, t_buf, np.ascontiguousarray(targets, dtype=self.dtype))
        self.kernel(self.queue, (-(-n // RUN),), None, np.int32(n), t_buf, *lut, c_buf, f_buf)
        cl.enqueue_copy(self.queue, coords, c_buf)
        cl.enqueue_copy(self.queue, chosen, f_buf)
        self.queue.finish()
        return coords.astype(np.float64, copy=False), chosen


def _default_device(cl):
    choice = os.environ.get("PYOPENCL_CTX")
    if choice:
        return cl.create_some_context(interactive=False).devices[0]
    devices = find_devices()
    if not devices:
        raise InversionError(
            "no OpenCL device found",
            expected="an OpenCL driver (e.g. the pocl CPU device of pyopencl[pocl]) or backend='numba'",
        )
    return devices[0]


_DEFAULT: OpenCLInverter | None = None


def default_inverter() -> OpenCLInverter:
    """The process-wide inverter on the default device (created on first use)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = OpenCLInverter()
    return _DEFAULT


def invert_opencl(tlut: TetraLUT, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``default_inverter().invert``: the "opencl" entry of ``BACKENDS``."""
    return default_inverter().invert(tlut, targets)
