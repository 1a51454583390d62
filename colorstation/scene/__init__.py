"""The scene: what is lit, by which projectors, in which colours (scene TOML, docs/formats.md).

- :mod:`.model`: :class:`Scene` and its parts (materials, room light,
  projectors, desired colours), plain immutable data.
- :mod:`.reader`: typed access to the TOML tables, errors naming file and key.
- :mod:`.load`: :func:`load_scene`, whole or not at all.
"""

from colorstation.scene.load import load_scene
from colorstation.scene.model import Scene

__all__ = ["Scene", "load_scene"]
