"""Results computed once per input, kept on disk in the user cache directory.

``cached(kind, inputs, build, cls=…, code=…)`` returns what ``build()``
returns, a frozen dataclass of arrays, from ``<cache>/<kind>/<key>.npz``
when a previous run stored it. The key hashes the inputs' bytes (arrays
with dtype and shape, numbers, strings) and the source of the modules in
``code``, so a changed LUT, material or algorithm misses the cache instead
of loading a stale result.

Safe by construction: files are written to a temporary name and renamed
(readers never see half a file); a process that misses an entry another
process is building waits for it (a lock file beside the entry, POSIX
``flock``; released when the builder exits, however it exits) and loads its
result instead of building it again (the test suite's two workers meet the
same LUTs at once); without ``flock`` (Windows), or past
:data:`BUILD_WAIT_S`, both build and the last rename wins; every file carries its key
and a digest of its arrays, checked on load; any unreadable, truncated or
mismatching file is rebuilt and replaced. A cache that cannot be written
(read-only home, full disk) costs the rebuild and one line on stderr.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import os
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from colorstation.cache.codec import from_arrays, to_arrays
from colorstation.cache.location import cache_dir

try:
    import fcntl
except ImportError:  # Windows: concurrent builders each build, as without the lock
    fcntl = None

KEY = "__key__"
DIGEST = "__digest__"
FORMAT = 1
"""Bumped when the file layout itself changes."""
MAX_ENTRIES = 48
"""Entries kept per kind; the least recently used go first (a few MB each)."""
BUILD_WAIT_S = 600.0
"""Longest wait for another process's build of the same entry (s) before building it here as well:
a hang guard (a TetraLUT builds in seconds), not a budget."""

_warned: set[str] = set()
_code_hashes: dict[tuple[str, ...], str] = {}


def code_version(modules: Sequence[str]) -> str:
    """Hash of the source files of the named modules (and numpy's version): the algorithm's identity."""
    names = tuple(modules)
    if names not in _code_hashes:
        h = hashlib.blake2b(f"{FORMAT} numpy {np.__version__}".encode(), digest_size=16)
        for name in names:
            h.update(name.encode())
            h.update(Path(importlib.import_module(name).__file__).read_bytes())
        _code_hashes[names] = h.hexdigest()
    return _code_hashes[names]


def input_key(kind: str, inputs: Mapping[str, object], code: Sequence[str]) -> str:
    """Hex key of ``kind`` for these inputs and this code."""
    h = hashlib.blake2b(f"{kind} {code_version(code)}".encode(), digest_size=20)
    for name in sorted(inputs):
        _feed(h, name, inputs[name])
    return h.hexdigest()


def _feed(h, name: str, value) -> None:
    h.update(name.encode())
    if isinstance(value, (tuple, list)):
        for i, item in enumerate(value):
            _feed(h, f"{name}.{i}", item)
    elif isinstance(value, (str, bytes)):
        h.update(value.encode() if isinstance(value, str) else value)
    else:
        a = np.ascontiguousarray(value)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())


def _digest(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.blake2b(digest_size=20)
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name} {a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def entry_path(kind: str, key: str) -> Path | None:
    """Where the entry lives, or None with the cache switched off."""
    root = cache_dir()
    return None if root is None else root / kind / f"{key}.npz"


def cached(kind: str, inputs: Mapping[str, object], build: Callable[[], object], *, cls, code: Sequence[str]):
    """``build()``'s result for ``inputs``, from the cache when a valid entry exists.

    Parameters
    ----------
    kind : str
        Sub-directory and part of the key (e.g. ``"tetra"``).
    inputs : mapping name → array, number, string or tuple of those
        Everything ``build`` depends on.
    build : callable () -> cls instance
    cls : the frozen dataclass type ``build`` returns (fields: arrays, tuples, numbers, dataclasses)
    code : names of the modules whose source defines the result
    """
    key = input_key(kind, inputs, code)
    path = entry_path(kind, key)
    if path is None:
        return build()
    found = _load(path, key, cls)
    if found is not None:
        return found
    with _building(path):
        found = _load(path, key, cls)  # built by the process that held the lock meanwhile
        if found is not None:
            return found
        result = build()
        _store(path, key, to_arrays(result))
    return result


def _lock_path(path: Path) -> Path:
    return path.parent / f".{path.stem}.lock"


@contextlib.contextmanager
def _building(path: Path):
    """Hold the entry's lock file while building it; a cache that cannot hold one builds unlocked."""
    handle = None
    if fcntl is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            handle = open(_lock_path(path), "ab")  # closed below: closing releases the lock
            deadline = time.monotonic() + BUILD_WAIT_S
            while True:
                try:
                    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        break
                    time.sleep(0.05)
        except OSError:  # unwritable: _store says so once
            if handle is not None:
                handle.close()
            handle = None
    try:
        yield
    finally:
        if handle is not None:
            handle.close()


def cached_file(kind: str, file: str | Path, build: Callable[[], object], *, cls, code: Sequence[str], inputs=None):
    """:func:`cached` keyed by a file's path and bytes as well as ``inputs`` (a parsed file, say).

    Only for files that hold everything they describe (not a glTF that names
    buffer files). An unreadable file goes straight to ``build``, which
    reports it as it always does.
    """
    try:
        data = Path(file).read_bytes()
    except OSError:
        return build()
    return cached(kind, {"file": str(Path(file).resolve()), "bytes": data, **(inputs or {})}, build, cls=cls, code=code)


def _load(path: Path, key: str, cls):
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
        stored_key, stored_digest = str(arrays.pop(KEY)), str(arrays.pop(DIGEST))
        if stored_key != key or stored_digest != _digest(arrays):
            return None
        result = from_arrays(cls, arrays)
        os.utime(path)  # marks it used, for the pruning
        return result
    except Exception:  # missing, truncated, corrupt or foreign: whatever np.load raises, rebuilding is the answer
        return None


def _prune(directory: Path) -> None:
    """Remove the least recently used entries beyond MAX_ENTRIES (another process may race: ignore)."""
    entries = []
    for p in directory.glob("*.npz"):
        try:
            entries.append((p.stat().st_mtime, p))
        except OSError:
            continue
    for _, p in sorted(entries, reverse=True)[MAX_ENTRIES:]:
        for gone in (p, _lock_path(p)):
            try:
                gone.unlink()
            except OSError:
                pass


def _store(path: Path, key: str, arrays: dict[str, np.ndarray]) -> None:
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **arrays, **{KEY: np.array(key), DIGEST: np.array(_digest(arrays))})
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        tmp = None
        _prune(path.parent)
    except OSError as exc:
        root = str(path.parent.parent)
        if root not in _warned:
            _warned.add(root)
            print(
                f"colorstation: cannot write the cache in {root} ({exc.strerror or exc}); "
                "set-up is recomputed on every run ($COLORSTATION_CACHE moves it)",
                file=sys.stderr,
            )
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
