"""The package's public API: a version, lazily imported names, nothing heavy at import."""

import subprocess
import sys

import colorstation


def test_version_is_the_installed_distributions():
    from importlib.metadata import version

    assert colorstation.__version__ == version("colorstation")


def test_every_public_name_resolves_to_its_module():
    for name in colorstation.__all__:
        assert getattr(colorstation, name) is not None, name
    assert colorstation.solve_frame.__module__ == "colorstation.solve.frame"
    assert "load_scene" in dir(colorstation)


def test_an_unknown_name_is_an_attribute_error():
    try:
        colorstation.no_such_thing  # noqa: B018
    except AttributeError as exc:
        assert "no_such_thing" in str(exc)
    else:
        raise AssertionError("no AttributeError")


def test_importing_the_package_imports_no_numerics():
    code = (
        "import sys, colorstation; print(sorted(m for m in ('numpy', 'scipy', 'colour', 'numba') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]"
