"""Stray light: the mock-up's interreflection, other projectors' black (seeds 000 Siegl et al., 001 Bimber).

patches.py (mesh → patches and receivers), formfactors.py (exact point-to-
triangle form factors, visibility rays), radiosity.py (spectral bounces),
flux.py (projector images → patch irradiance), compensation.py (the fixed
point with the solve, black levels).
"""
