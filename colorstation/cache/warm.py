"""Compiling a recorded list of kernel signatures up front, on every core, into numba's cache.

A run that meets its kernels one after another compiles each on its first
call; two processes that meet the same kernel (the test suite's two xdist
workers) both compile it, and numba keeps whichever finishes. A list of the
signatures such a run compiles (:func:`record`, read from numba's cache index
after the run) lets a later run compile each exactly once before it starts:
:func:`warm` hands the list's modules to a pool of processes, one per core,
biggest module first; the run then loads every listed kernel from the cache.

The list is a text file, one kernel signature a line::

    module<TAB>attribute<TAB>signature

``attribute`` is the dispatcher's name in ``module`` and ``signature`` numba's
``repr`` of the argument types (``Literal[int](0)`` for a literal), optionally
``-> return type`` for a kernel declared with its signature. A line that no
longer fits the code (a kernel renamed, its arguments changed) is reported
and skipped: the run compiles what it calls, as without the list.
"""

from __future__ import annotations

import argparse
import importlib
import multiprocessing
import pkgutil
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from colorstation.cache.precompile import cores, is_cached

HEADER = (
    "# Kernel signatures the test suite compiles: module, dispatcher, numba argument types (tab-separated).\n"
    "# Written by `python -m colorstation.cache.warm record tests/numba_kernels.txt` after a whole run;\n"
    "# tests/conftest.py compiles them on every core before the workers run tests (docs/formats.md).\n"
)
_LITERAL = re.compile(r"Literal\[(int|bool)\]\(([^()]*)\)")


def _namespace() -> dict:
    from numba.core import types

    return {k: v for k, v in vars(types).items() if not k.startswith("_")}


def signature_text(signature) -> str:
    """numba's ``repr`` of ``signature`` (a tuple of types or a typed Signature), one line."""
    return repr(tuple(signature)) if isinstance(signature, tuple) else repr(signature)


def parse_signature(text: str):
    """The numba signature of :func:`signature_text`'s ``text``: a tuple of types, or a Signature for
    ``(…) -> type``; ValueError when it does not parse."""
    args, _, returns = _LITERAL.sub(r"literal(\2)", text).partition(" -> ")
    try:
        ns = _namespace()  # numba's own type names and nothing else: no builtins
        parsed = eval(args, {"__builtins__": {}}, ns)
        parsed = parsed if isinstance(parsed, tuple) else (parsed,)
        return eval(returns, {"__builtins__": {}}, ns)(*parsed) if returns else parsed
    except Exception as error:
        raise ValueError(f"not a numba signature: {text!r} ({error})") from error


def read_list(path: Path) -> list[tuple[str, str, str]]:
    """The (module, attribute, signature text) lines of the list at ``path``; [] when it does not exist."""
    if not Path(path).exists():
        return []
    rows = []
    for number, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split("\t")
        if len(parts) != 3:
            raise ValueError(f"{path}:{number}: expected module<TAB>attribute<TAB>signature, got {line[:80]!r}")
        rows.append((parts[0], parts[1], parts[2]))
    return rows


def dispatchers(package: str = "colorstation", skip: tuple[str, ...] = ("colorstation.gui",)):
    """(module, attribute, dispatcher) of every numba kernel with ``cache=True`` defined in ``package``."""
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    root = importlib.import_module(package)
    names = [package] + [m.name for m in pkgutil.walk_packages(root.__path__, package + ".")]
    for name in sorted(names):
        if name.startswith(skip) or name.endswith("__main__"):
            continue
        try:
            module = importlib.import_module(name)
        except Exception:  # an optional back end whose library is missing has no kernels to record
            continue
        for attribute, value in sorted(vars(module).items()):
            if isinstance(value, Dispatcher) and value.py_func.__module__ == name:
                if not isinstance(getattr(value, "_cache", None), NullCache):
                    yield name, attribute, value


def record(package: str = "colorstation") -> list[tuple[str, str, str]]:
    """(module, attribute, signature text) of every signature numba's cache holds for ``package``'s
    kernels and their current source (its index; entries of an older source do not count)."""
    rows = set()
    for module, attribute, dispatcher in dispatchers(package):
        try:
            index = dispatcher._cache._cache_file._load_index()
        except Exception:  # no index yet, or an unreadable one: nothing to record
            continue
        for key in index:
            text = signature_text(key[0])
            if "\t" not in text and "\n" not in text:
                rows.add((module, attribute, text))
    return sorted(rows)


def write_list(path: Path, rows: list[tuple[str, str, str]]) -> None:
    """Write ``rows`` (module, attribute, signature text) as the list at ``path``."""
    Path(path).write_text(HEADER + "".join(f"{m}\t{a}\t{s}\n" for m, a, s in rows), encoding="utf-8")


def _parsed(text: str):
    """:func:`parse_signature` of ``text`` and its argument types (a tuple) alone."""
    signature = parse_signature(text)
    return signature, (tuple(signature.args) if hasattr(signature, "args") else signature)


def _compile_module(module: str, entries: list[tuple[str, str]]) -> tuple[str, int, float, list[str]]:
    """Compile (or load) ``module``'s listed kernels: (module, compiled count, seconds, problems)."""
    started, compiled, problems = time.perf_counter(), 0, []
    try:
        namespace = importlib.import_module(module)
    except Exception as error:
        return module, 0, time.perf_counter() - started, [f"{module}: not importable ({error})"]
    for attribute, text in entries:
        dispatcher = getattr(namespace, attribute, None)
        try:
            signature, args = _parsed(text)
            if dispatcher is None or not hasattr(dispatcher, "overloads"):
                raise LookupError("no such kernel")
            if args in dispatcher.overloads:  # declared with its signature: compiled at import
                continue
            if not is_cached(dispatcher, args):
                compiled += 1
            dispatcher.compile(signature)
        except Exception as error:  # the code changed since the list was recorded: the run compiles it
            problems.append(f"{module}.{attribute}{text[:60]}…: {type(error).__name__}: {str(error)[:120]}")
    return module, compiled, time.perf_counter() - started, problems


def _all_cached(module: str, entries: list[tuple[str, str]]) -> bool:
    """Whether numba's cache holds every one of ``module``'s listed signatures (False when in doubt)."""
    try:
        namespace = importlib.import_module(module)
        for attribute, text in entries:
            args = _parsed(text)[1]
            dispatcher = getattr(namespace, attribute)
            if args not in dispatcher.overloads and not is_cached(dispatcher, args):  # (declared ones: at import)
                return False
    except Exception:  # a stale line: the pool reports it
        return False
    return True


def warm(rows: list[tuple[str, str, str]], processes: int | None = None, say=print) -> tuple[int, float]:
    """Compile ``rows`` (from :func:`read_list`) into numba's cache in ``processes`` processes (the
    CPUs, by default), one module a task: those with a kernel declared with its signature first,
    then the modules with most signatures.

    ``say`` gets one line per problem and a summary. Returns (signatures compiled, wall seconds).
    """
    started = time.perf_counter()
    modules: dict[str, list[tuple[str, str]]] = {}
    for module, attribute, text in rows:
        modules.setdefault(module, []).append((attribute, text))
    modules = {m: entries for m, entries in modules.items() if not _all_cached(m, entries)}
    if not modules:  # a warm run: reading the indexes here is cheaper than starting processes that load them
        return 0, time.perf_counter() - started
    # kernels declared with their signature compile when their module is imported (by a worker
    # collecting its tests, meanwhile): first; then the modules with most signatures
    order = sorted(modules, key=lambda m: (not any(" -> " in t for _, t in modules[m]), -len(modules[m])))
    compiled = 0
    workers = max(1, min(processes or cores(), len(order)))
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for future in as_completed([pool.submit(_compile_module, m, modules[m]) for m in order]):
            _, count, _, problems = future.result()
            compiled += count
            for problem in problems:
                say(f"colorstation: skipped a listed kernel, {problem}")
    return compiled, time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    """``record LIST`` writes the list from numba's cache; ``compile LIST [--processes N]`` warms it."""
    parser = argparse.ArgumentParser(prog="python -m colorstation.cache.warm", description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=("record", "compile"))
    parser.add_argument("list", type=Path, help="the list file (module, attribute, signature a line)")
    parser.add_argument("--processes", type=int, default=None, help="compiling processes (default: the CPUs)")
    parser.add_argument("--package", default="colorstation", help="the package whose kernels `record` lists")
    args = parser.parse_args(argv)
    if args.action == "record":
        rows = record(args.package)
        write_list(args.list, rows)
        print(f"colorstation: {len(rows)} kernel signatures written to {args.list}")
        return 0
    rows = read_list(args.list)
    compiled, seconds = warm(rows, args.processes, say=lambda line: print(line, flush=True))
    print(f"colorstation: {compiled} of {len(rows)} listed kernel signatures compiled in {seconds:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
