"""solve/compiled.late_kernels names the signatures a frame calls after its fallback, so that compiling
them while the nearest kernel's helper runs (cache.precompile) is the compilation the frame needs."""

from colorstation.solve.compiled import late_kernels
from colorstation.solve.frame import SolveOptions


def test_a_frame_calls_the_late_kernels_in_the_listed_signatures(station):
    frame = station.solve("main", "vivid", SolveOptions(out_of_gamut="nearest"))
    assert frame.stats()["in_gamut_fraction"] < 1.0  # the fallback ran, and the prediction after it
    for dispatcher, signature in late_kernels():
        assert signature in dispatcher.signatures, dispatcher.py_func.__name__
