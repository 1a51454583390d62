"""The engine never imports Qt or the GUI package (architecture rule)."""

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import colorstation

FORBIDDEN = ("PyQt6", "PyQt5", "PySide6", "PySide2", "gui", "pyqtgraph")
ENGINE = Path(colorstation.__file__).parent


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0], node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module.split(".")[0], node.lineno


def test_no_engine_module_imports_qt_or_gui():
    offenders = [
        f"{p.relative_to(ENGINE.parent)}:{line} imports {name}"
        for p in ENGINE.rglob("*.py")
        for name, line in _imports(p)
        if name in FORBIDDEN
    ]
    assert offenders == []


def test_importing_every_engine_module_loads_no_qt():
    names = [m.name for m in pkgutil.walk_packages([str(ENGINE)], "colorstation.")]
    assert "colorstation.scene" in names
    code = (
        "import importlib, sys\n"
        f"for n in {names!r}:\n    importlib.import_module(n)\n"
        f"bad = [m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r}]\n"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
