import os

# Qt tests run offscreen on every machine (CI has no display).
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
