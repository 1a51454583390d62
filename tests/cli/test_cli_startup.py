"""A CLI call imports only what its command needs: --help and scene errors answer before the engine loads."""

import subprocess
import sys

import pytest

HEAVY = ("numpy", "scipy", "colour", "numba", "trimesh", "matplotlib", "PyQt6")

PROBE = (
    "import sys\n"
    "from colorstation.cli import main\n"
    "try:\n"
    "    code = main(sys.argv[1:])\n"
    "except SystemExit as exc:\n"
    "    code = exc.code\n"
    f"print('LOADED', sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})), file=sys.stderr)\n"
    "sys.exit(code)\n"
)


def _call(*args, cwd=None):
    done = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True, timeout=120, cwd=cwd)
    loaded = next(line for line in done.stderr.splitlines() if line.startswith("LOADED"))
    return done, loaded


def test_help_imports_no_heavy_package():
    done, loaded = _call("--help")
    assert done.returncode == 0 and "compensate" in done.stdout and "bench" in done.stdout
    assert "cache" in done.stdout.lower()  # the epilog says where the cache lives
    assert loaded == "LOADED []"


@pytest.mark.parametrize(
    "command", [["compensate", "--help"], ["bench", "startup", "--help"], ["instrument", "--help"]]
)
def test_sub_command_help_imports_no_heavy_package(command):
    done, loaded = _call(*command)
    assert done.returncode == 0 and "usage: colorstation" in done.stdout
    assert loaded == "LOADED []"


def test_toml_syntax_error_is_reported_before_the_engine_loads(tmp_path):
    scene = tmp_path / "broken.toml"
    scene.write_text('name = "door"\n[mesh\npath = "door.obj"\n')
    done, loaded = _call("compensate", str(scene), "--variant", "sand", "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert str(scene) in done.stderr and "not valid TOML" in done.stderr and "line 2" in done.stderr
    assert loaded == "LOADED []"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["compensate", "validate"])
def test_missing_scene_is_reported_before_the_engine_loads(tmp_path, command):
    missing = tmp_path / "nowhere.toml"
    extra = ["--out", str(tmp_path / "o")] + (["--projector", "main", "--simulate"] if command == "validate" else [])
    done, loaded = _call(command, str(missing), "--variant", "sand", *extra)
    assert done.returncode == 2 and "file not found" in done.stderr and str(missing) in done.stderr
    assert loaded == "LOADED []"
