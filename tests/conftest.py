import os

# Qt tests run offscreen on every machine (CI has no display).
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

# The user cache (colorstation.cache) goes to a directory of this test session, not the home directory.
if "COLORSTATION_CACHE" not in os.environ:
    import atexit
    import shutil
    import tempfile

    _cache = tempfile.mkdtemp(prefix="colorstation-test-cache-")
    os.environ["COLORSTATION_CACHE"] = _cache
    atexit.register(shutil.rmtree, _cache, True)
