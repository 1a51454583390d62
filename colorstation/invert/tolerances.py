"""The one tolerance object of the inversion, each value with where it comes from.

Barycentric quantities (α, β, γ, δ = 1 − α − β − γ of eq. 7) are
dimensionless: 1 is the size of the tetrahedron along that coordinate. Node
coordinates are in the units of the LUT nodes (drive values 0…1).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class InversionTolerances:
    """Tolerances shared by TetraLUT.build, every backend and the tests."""

    inside_float64: float = 1e-9
    """ε of the inside test α, β, γ ≥ −ε and α + β + γ ≤ 1 + ε in float64.

    Rounding of eq. 7 is about cond(M_XYZ) · 1e-16; a target computed as the
    forward image of a gamut-surface point (one channel at 0 or 1) lands
    within ~1e-13 of the face, so 1e-9 accepts it with a wide margin while a
    target outside by more than 1e-9 of a tetrahedron's height is rejected.
    """

    inside_float32: float = 1e-3
    """ε of the inside test in a float32 kernel (OpenCL device without fp64).

    Rounding the target itself to float32 moves it by ~6e-8 · |XYZ|; across a
    thin tetrahedron (a cell next to a channel's black node, ~2e-4 · |XYZ|
    high in that channel's direction) that is ~3e-4 barycentric, so gamut-
    surface targets need 1e-3. In XYZ this admits ≤ 1e-3 of a cell's extent.
    """

    cull_margin: float = 2e-3
    """Barycentric inflation of each tetrahedron when the bin index culls it.

    Must exceed every inside ε above (a tetrahedron that accepts a target at
    −ε must be listed in that target's bin); the margin only adds candidates.
    """

    bin_slack: float = 1e-3
    """Relative growth of every bin box (of the bin width) in the cull.

    A target on a bin edge may be rounded into the neighbouring bin when its
    bin coordinate is computed (in float32 on a device); growing the boxes by
    0.1 % of a bin keeps the candidate lists conservative.
    """

    degenerate: float = 1e-12
    """A tetrahedron is degenerate when |det M_XYZ| ≤ this · |e1| |e2| |e3|.

    This ratio is the volume relative to its edge box; 1e-12 is ~1e4 float64
    ulps, below any measured LUT cell (noise gives ratios ≥ 1e-6) and above
    the rounding of exactly flat cells (coincident or collinear nodes).
    """

    separation: float = 1e-9
    """Slack of the face-plane separation test of two tetrahedra (barycentric).

    A shared vertex has barycentric exactly 0 or 1 up to rounding (~1e-15 ·
    cond); 1e-9 treats it as on the plane.
    """

    shortcut: float = 1e-9
    """A target with min-barycentric above this is strictly inside its tetrahedron.

    Only then may a backend take the previous pixel's (exclusive) tetrahedron
    without scanning the bin; above the float64 rounding of eq. 7.
    """

    coords_float64: float = 1e-9
    """Agreement of two float64 backends on node coordinates (node units).

    Coordinates come from eq. 9 with barycentrics equal to ~1e-13; two
    backends picking neighbouring tetrahedra for a target on a shared face
    give the same point up to the inside ε times the cell size.
    """

    coords_float32: float = 2e-4
    """Agreement of a float32 device with the float64 reference (node units).

    Barycentric rounding ≤ 3e-4 (see inside_float32) times the cell size in
    that direction (≤ 0.1 node units on a 12-node axis, and the thin cells
    are the short ones) gives ≤ 3e-5; measured 2e-6 on the synthetic LUT.
    """

    split_float64: float = 1e-9
    """Agreement of the split's fused kernels (colorstation.split.fused) with its vectorised path (linear light).

    Both run the same steps in the same order; only the inversion's fused
    multiply-adds differ (~1e-16). A settle or stall test landing on the
    other side of its threshold would move a split by ~1e-4 (SETTLED_RTOL):
    this tolerance says that did not happen.
    """

    lab_float64: float = 1e-9
    """Agreement in CIELAB and ΔE* of a numba colour prediction with colour-science's (split.predict).

    The same formulas; a cube root (numba's cbrt against colour's sign-preserving
    power) and the white's division differ by a few ulps, ~1e-13 in L*a*b*.
    """

    roundtrip_XYZ: float = 1e-9
    """Relative agreement of forward(invert(x)) with x (of max |XYZ| of the LUT)."""


TOL = InversionTolerances()
