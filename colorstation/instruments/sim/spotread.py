"""A stand-in ``spotread`` executable (ArgyllCMS) instead of a pty: a script that answers
from a state file, so the spotread driver runs its real subprocess protocol in tests."""

from __future__ import annotations

import json
import os
import stat
import sys
import tempfile
from decimal import Decimal
from pathlib import Path

import numpy as np

from colorstation.instruments.sim.pty import Faults

_SPOTREAD_SCRIPT = """\
import json, sys, time
from pathlib import Path
here = Path(__file__).resolve().parent
state = json.loads((here / "state.json").read_text())
runs = here / "runs.jsonl"
n = len(runs.read_text().splitlines()) if runs.exists() else 0
with open(runs, "a") as f:
    f.write(json.dumps(sys.argv[1:]) + "\\n")
kind, after, times = state["fault"]
fault = kind if kind and n >= after and (times is None or n < after + times) else None
time.sleep(state["seconds"])
if fault in ("timeout", "mute"):
    time.sleep(3600)
if fault == "garbage":
    print("\\x8f#?? no such thing"); sys.exit(0)
if fault in ("error", "disconnect"):
    print("\\n\\nSpot read failed due to misread (Instrument misread)")
    print("Hit Esc or Q to give up, any other key to retry:"); sys.stdin.read(1); sys.exit(1)
out = state["output"]
if fault == "short":
    out = out[: len(out) // 2]
sys.stdout.write(out)
"""


class SimSpotread:
    """A stand-in ``spotread`` executable printing what ``spotread -s -x`` prints.

    It has the simulators' interface (``start``/``stop``, ``port``,
    ``set_spectrum``, ``served``, ``faults``) plus :attr:`executable`, the
    script to pass to the spotread driver. Its argument lists are recorded,
    one per run, in :meth:`runs`.
    """

    model, grid_nm = "spotread", (380.0, 780.0, 10.0)

    def __init__(
        self,
        spectrum=None,
        *,
        measure_seconds: float = 0.0,
        faults: Faults | None = None,
        directory: str | os.PathLike | None = None,
    ):
        self.measure_seconds = float(measure_seconds)
        self.faults = faults or Faults()
        self.port = "1"
        self._own_dir = directory is None
        self.directory = Path(directory or tempfile.mkdtemp(prefix="colorstation-spotread-"))
        self.executable = str(self.directory / "spotread")
        self.served: np.ndarray | None = None
        self.served_XYZ: np.ndarray | None = None
        self._spectrum = spectrum

    def start(self) -> SimSpotread:
        self.directory.mkdir(parents=True, exist_ok=True)
        script = Path(self.executable)
        script.write_text(f"#!{sys.executable}\n{_SPOTREAD_SCRIPT}")
        script.chmod(script.stat().st_mode | stat.S_IXUSR)
        from colorstation.instruments.sim.pty import default_spectrum

        self.set_spectrum(*(self._spectrum if self._spectrum is not None else default_spectrum()))
        return self

    def set_spectrum(self, wavelength_nm, radiance) -> None:
        """Write the output of the next run for this spectrum."""
        import colour

        from colorstation.colorimetry import spectral_to_XYZ
        from colorstation.spectra import resample

        start, end, step = self.grid_nm
        values = resample(wavelength_nm, radiance, colour.SpectralShape(start, end, step), source="simulator")
        text = [f"{1000.0 * v:g}" for v in values]
        self.served = np.array([float(Decimal(t).scaleb(-3)) for t in text])
        grid = np.arange(start, end + step / 2, step)
        X, Y, Z = spectral_to_XYZ(resample(grid, self.served))
        self.served_XYZ = np.array([float(f"{c:f}") for c in (X, Y, Z)])
        s = max(X + Y + Z, 1e-12)
        output = (
            f"Spectrum from {start:.3f} to {end:.3f} nm in {len(text)} steps\n{', '.join(text)}\n"
            f"Peak value {max(values) * 1000:f} at (aprox.) 550.0 nm\n\n"
            f" Result is XYZ: {X:f} {Y:f} {Z:f}, Yxy: {Y:f} {X / s:f} {Y / s:f}\n"
        )
        f = self.faults
        state = {"output": output, "seconds": self.measure_seconds, "fault": [f.kind, f.after, f.times]}
        tmp = self.directory / "state.json.tmp"
        tmp.write_text(json.dumps(state))
        os.replace(tmp, self.directory / "state.json")

    def runs(self) -> list[list[str]]:
        """The argument list of every run so far."""
        path = self.directory / "runs.jsonl"
        return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []

    def stop(self) -> None:
        if self._own_dir:
            for path in self.directory.iterdir():
                path.unlink()
            self.directory.rmdir()

    def __enter__(self) -> SimSpotread:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
