"""The colorstation review station (desktop app, PyQt6) on the engine's public API.

Layers, napari style:

- :mod:`gui.model.review`, :mod:`gui.model.pose_sources`, :mod:`gui.model.imaging`, :mod:`gui.model.surface`:
  Qt-free state and numpy; the models announce changes through events.
- :mod:`gui.workers`: scene loading and frame solving off the UI thread (latest wins).
- :mod:`gui.views`: widgets that take the model and listen to it.
- :mod:`gui.outputs.windows`: full-screen projector output windows.
- :mod:`gui.window`: the main window's layout, theme and menus; :mod:`gui.app`: the main window that wires them.
- :mod:`gui.cli`: ``colorstation gui`` and ``colorstation-gui``.
- :mod:`gui.bench`: the live-overlay benchmark (``python -m gui.bench``).

The engine (``colorstation``) never imports this package.
"""
