"""Benchmarks behind ``colorstation bench``: synthetic inputs, peers, measurements.

``synthetic`` makes the non-additive LUT and image-like targets, ``peers``
wraps the methods we compare against, ``invert`` runs the inversion bench.
"""
