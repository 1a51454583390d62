"""A projector model fitted to sparse LUT readings (issue 16, docs/lut_model.md).

- :mod:`.ramps`: per-channel tone curves and ramp spectra from the readings on the axes.
- :mod:`.fit`: the additive model, the white-segment term and the residual correction.
- :mod:`.sparse`: when a LUT is sparse, the dense LUT sampled from the model and the fit report.
"""
