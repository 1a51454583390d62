"""Compensation outputs (docs/formats.md, "Compensation output").

Per projector NAME in DIR: ``NAME.rgb.npy`` (float32 (h, w, 3), NaN off the
object), ``NAME.rgb.png`` (16-bit RGB, 0 where NaN), ``NAME.mask.png``
(uint8 classes), ``NAME.de.npy`` (float32 predicted ΔE); ``stats.json`` for
all. Files are written to a temporary name and renamed, so a reader never
sees a half-written file; :class:`OutputSet` writes a run's files as a set.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np
from PIL import Image

from colorstation.errors import ColorstationError, os_errors


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _deflate(data: bytes) -> bytes:
    """zlib stream of ``data`` at level 1 with run-length matches only (Z_RLE): 0.06 s against 0.10 s
    for a 1400 × 1050 frame (level 6 took 1.6× level 1), the file 11 % larger (black off the object)."""
    packer = zlib.compressobj(1, zlib.DEFLATED, 15, 9, zlib.Z_RLE)
    return packer.compress(data) + packer.flush()


def png16_bytes(rgb: np.ndarray) -> bytes:
    """A 16-bit RGB PNG of drive values (h, w, 3) 0…1 (NaN → 0).

    PIL writes no 16-bit RGB PNG, so this builds the file directly (PNG spec:
    IHDR bit depth 16, colour type 2, big-endian samples, filter 0 per row).
    """
    h, w, _ = rgb.shape
    values = np.round(np.clip(np.nan_to_num(rgb, nan=0.0), 0.0, 1.0) * 65535).astype(">u2")
    raw = np.concatenate(
        [np.zeros((h, 1), dtype=np.uint8), values.reshape(h, w * 3).view(np.uint8).reshape(h, w * 6)], axis=1
    )

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", _deflate(raw.tobytes())) + chunk(b"IEND", b"")


def write_projector_outputs(directory: str | Path, frame) -> list[Path]:
    """Write one :class:`~colorstation.solve.frame.ProjectorFrame`'s files; returns their paths."""
    directory = Path(directory)
    with os_errors(ColorstationError, "cannot create output directory", file=directory):
        directory.mkdir(parents=True, exist_ok=True)
    name = frame.name
    paths = {
        "rgb.npy": directory / f"{name}.rgb.npy",
        "rgb.png": directory / f"{name}.rgb.png",
        "mask.png": directory / f"{name}.mask.png",
        "de.npy": directory / f"{name}.de.npy",
    }
    for key in ("rgb.npy", "de.npy"):
        array = frame.rgb if key == "rgb.npy" else frame.delta_E
        tmp = paths[key].with_name(paths[key].name + ".part.npy")
        np.save(tmp, np.ascontiguousarray(array, dtype=np.float32))
        os.replace(tmp, paths[key])
    _atomic_write(paths["rgb.png"], png16_bytes(frame.rgb))
    tmp = paths["mask.png"].with_name(paths["mask.png"].name + ".part")
    Image.fromarray(np.ascontiguousarray(frame.mask, dtype=np.uint8), mode="L").save(tmp, format="PNG")
    os.replace(tmp, paths["mask.png"])
    return list(paths.values())


def write_stats(directory: str | Path, stats: dict) -> Path:
    """Write ``stats.json`` (per projector stats plus run information)."""
    path = Path(directory) / "stats.json"
    _atomic_write(path, (json.dumps(stats, indent=2, allow_nan=False, default=_jsonable) + "\n").encode())
    return path


SUFFIXES = (".rgb.npy", ".rgb.png", ".mask.png", ".de.npy")


class OutputSet:
    """A compensation run's files, written as one set::

        with OutputSet(directory) as out:
            for frame in frames:
                out.write_projector(frame)
            out.write_stats(stats)

    Every file is first written into a staging folder inside ``directory``; if anything
    fails before the block ends (a solve error, a full disk) the staging folder is removed
    and ``directory`` keeps the previous set untouched. When the block ends the files move
    in by rename: ``stats.json`` goes first (a folder without it holds no complete set),
    then the projectors' files, then the new ``stats.json``, which lists the set's files
    (``"files"``) and is the mark of a complete set. Files of the previous set that the new
    one does not replace (another projector's) are removed, so no mixed set is left; other
    files in ``directory`` are not touched.
    """

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        self._stats: dict | None = None
        self._files: list[str] = []
        self._staging: Path | None = None

    def __enter__(self) -> OutputSet:
        with os_errors(ColorstationError, "cannot create output directory", file=self.directory):
            self.directory.mkdir(parents=True, exist_ok=True)
            self._staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=self.directory))
        return self

    def write_projector(self, frame) -> None:
        """Stage one :class:`~colorstation.solve.frame.ProjectorFrame`'s four files."""
        self._files += [p.name for p in write_projector_outputs(self._staging, frame)]

    def write_stats(self, stats: dict) -> None:
        """Stage ``stats.json``; it is written, with the ``files`` of the set, when the block ends."""
        self._stats = stats

    def __exit__(self, kind, value, traceback) -> None:
        try:
            if kind is None:
                self._commit()
        finally:
            shutil.rmtree(self._staging, ignore_errors=True)

    def _commit(self) -> None:
        stats_path = self.directory / "stats.json"
        previous = _set_files(stats_path)
        with os_errors(
            ColorstationError,
            "cannot move the outputs into place",
            file=self.directory,
            expected="a writable output directory (without stats.json it holds no complete set)",
        ):
            write_stats(self._staging, {**(self._stats or {}), "files": sorted(self._files)})
            stats_path.unlink(missing_ok=True)
            for name in self._files:
                os.replace(self._staging / name, self.directory / name)
            for name in previous - set(self._files):
                (self.directory / name).unlink(missing_ok=True)
            os.replace(self._staging / "stats.json", stats_path)


def _set_files(stats_path: Path) -> set[str]:
    """The files of the set a ``stats.json`` describes: its ``files``, or (older runs) its projectors'."""
    try:
        stats = json.loads(stats_path.read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(stats, dict):
        return set()
    files = stats.get("files")
    if isinstance(files, list):
        names = {f for f in files if isinstance(f, str)}
    else:
        projectors = stats.get("projectors") if isinstance(stats.get("projectors"), dict) else {}
        names = {f"{p}{suffix}" for p in projectors for suffix in SUFFIXES}
    return {n for n in names if Path(n).name == n and n.endswith(SUFFIXES)}  # never a path elsewhere


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
