"""``measure lut --plan sparse --budget N``: the readings that constrain the LUT model best.

The model (colorstation.lut.model, docs/lut_model.md) needs, in this order:

1. the full **grid**, n³ readings: the largest n (≥ 3) that leaves room for
   the rest; its edges are the three ramps, its body pins the white
   segment and the residual correction;
2. **ramp mid-steps**: one reading between each pair of grid nodes on each
   channel's ramp, 3·(n − 1) readings, so each tone curve is fitted on
   2n − 1 points (the tone curve errs first where a grid is sparse);
3. **mixed colours**, whatever budget is left: first the gray axis between
   grid nodes (where the white segment changes fastest), then a scrambled
   Sobol sequence (scipy.stats.qmc, fixed seed: the plan is reproducible and
   resumable) in the cube's interior, the colours between grid nodes that
   the leave-out estimate checks.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from colorstation.errors import MeasurementError

MIN_GRID = 3
SOBOL_SEED = 16


def plan_grid(budget: int) -> int:
    """Nodes per channel of the grid of a sparse plan within ``budget`` readings."""
    n = MIN_GRID
    while (n + 1) ** 3 + 3 * n <= budget:
        n += 1
    if n**3 + 3 * (n - 1) > budget:
        raise MeasurementError(
            f"a budget of {budget} readings is too small",
            key="--budget",
            expected=f"at least {MIN_GRID**3 + 3 * (MIN_GRID - 1)} readings (a 3³ grid and its ramp mid-steps)",
        )
    return n


def sparse_plan(budget: int) -> tuple[tuple[tuple[float, ...], ...], tuple[tuple[float, float, float], ...]]:
    """Grid nodes (three tuples, 0…1) and extra patches ((m, 3) drive values) of a sparse plan.

    ``n³ + m == budget`` exactly for budgets above the minimum; see the module doc for the order.
    """
    n = plan_grid(budget)
    axis = np.linspace(0.0, 1.0, n)
    mids = (axis[:-1] + axis[1:]) / 2
    extra = [tuple(float(v) if c == ch else 0.0 for c in range(3)) for ch in range(3) for v in mids]
    left = budget - n**3 - len(extra)
    gray = [(float(v),) * 3 for v in mids[:left]]
    extra += gray
    left -= len(gray)
    if left > 0:
        sobol = qmc.Sobol(3, scramble=True, seed=SOBOL_SEED).random_base2(int(np.ceil(np.log2(left))))
        extra += [tuple(float(x) for x in 0.05 + 0.9 * p) for p in sobol[:left]]
    nodes = tuple(float(x) for x in axis)
    return (nodes, nodes, nodes), tuple(extra)
