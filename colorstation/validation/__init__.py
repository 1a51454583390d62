"""ΔE validation on the object: measure the compensated colour where it lands, and report it.

- :mod:`.plan`: validation points (stratified over each material's compensable surface, or given pixels).
- :mod:`.measure`: journaled, resumable measurement; the simulated projection and instrument.
- :mod:`.criteria`: ΔL ΔC ΔH, statistics, DisplayCAL-style criteria and verdict (pure functions).
- :mod:`.report`: per-point results, ``report.json``, ``points.csv``, ``report.html``.
- :mod:`.run`: :func:`~colorstation.validation.run.validate`, what ``colorstation validate`` runs.
"""
