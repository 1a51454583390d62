"""The project's own projector physics: demo LUTs, test round trips, truth on the object.

- :mod:`.projector`: :class:`ProjectorModel`, ``L_c(I, λ)`` of a DLP projector.
- :mod:`.physics`: radiance and XYZ on the object (eq. 4, formats.md ambient),
  simulated spectroradiometer readings of a LUT grid.
- :mod:`.demo_scene`: ``build_demo(directory)`` writes the bundled demo.
"""
