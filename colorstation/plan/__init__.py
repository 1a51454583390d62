"""Pose guidance (issue 15): where to put the projectors before a review.

:mod:`~colorstation.plan.region` reads the region file (allowed box, aim point,
constraints), :mod:`~colorstation.plan.score` scores a pose with the station's
own prediction (the frames ``compensate`` would solve, area-weighted) and
:mod:`~colorstation.plan.search` searches the region (Latin hypercube, then an
evolution strategy around the best). The CLI is ``colorstation plan poses``.
"""
