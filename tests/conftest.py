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

# --doctest-modules would collect each directory's conftest.py as a module named "conftest"; two
# of them in one run (`pytest tests/gui tests/schema`) then clash. They hold fixtures, not doctests.
collect_ignore_glob = ["*/conftest.py"]
