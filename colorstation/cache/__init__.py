"""On-disk cache of once-per-LUT set-up in the user cache directory.

``location.cache_dir()`` says where (standard library only, for ``--help``);
``store.cached(kind, inputs, build, cls=…, code=…)`` loads or builds an entry.
"""
