"""``colorstation gui`` / ``colorstation-gui``: registration, screenshots, errors."""

from __future__ import annotations

import numpy as np
import pytest
from PyQt6.QtGui import QImage
from test_gui_app import _pixels
from test_gui_models import FakeStation, fake_split

import colorstation.split.overlap
import colorstation.station
from colorstation.cli import build_parser
from colorstation.cli import main as colorstation_main
from colorstation.errors import ColorstationError
from colorstation.simulate.demo_scene import build_demo
from gui import app as gui_app
from gui import cli as gui_cli
from gui.model import imaging


@pytest.fixture
def fake_engine(monkeypatch, qapp):
    monkeypatch.setattr(colorstation.station, "Station", lambda path: FakeStation(path))
    monkeypatch.setattr(colorstation.split.overlap, "solve_overlapping", fake_split)


def test_gui_command_is_registered_through_the_entry_point():
    args = build_parser().parse_args(["gui", "scene.toml", "--variant", "sand", "--screenshot", "x.png"])
    assert args.func is gui_cli.run
    assert (args.scene, args.variant, args.screenshot, args.out_of_gamut) == ("scene.toml", "sand", "x.png", "black")


def test_screenshot_after_the_first_frames(fake_engine, tmp_path):
    out = tmp_path / "shot.png"
    args = build_parser().parse_args(
        [
            "gui",
            "fake.toml",
            "--variant",
            "red",
            "--view",
            "heatmap",
            "--out-of-gamut",
            "clip",
            "--screenshot",
            str(out),
            "--size",
            "1000x700",
        ]
    )
    assert args.func(args) == 0
    image = QImage(str(out))
    assert (image.width(), image.height()) == (1000, 700)


def test_screenshot_shows_the_split_unless_no_split(fake_engine, monkeypatch, tmp_path):
    stations = []
    monkeypatch.setattr(
        colorstation.station, "Station", lambda path: stations.append(FakeStation(path)) or stations[-1]
    )

    def overlap_outline(extra):
        out = tmp_path / f"shot{len(stations)}.png"
        assert colorstation_main(["gui", "fake.toml", "--screenshot", str(out), "--size", "1000x700", *extra]) == 0
        return int(np.all(_pixels(QImage(str(out))) == imaging.OVERLAP_COLOUR, axis=-1).sum())

    split = overlap_outline([])
    assert {scale for _, _, scale in stations[-1].pairs} == {0.05, 0.25, 1.0}  # warm-up, split, full image
    alone = overlap_outline(["--no-split"])  # the legend's swatch only
    assert stations[-1].pairs == []
    assert split > alone + 500, (split, alone)  # the class-3 outline of the split in the 2D view


def test_colorstation_gui_script_plays_a_trajectory(fake_engine, tmp_path):
    from colorstation.poses import look_at
    from colorstation.tracking.replay import TrajectorySample, write_trajectory

    traj = tmp_path / "t.jsonl"
    write_trajectory(traj, [TrajectorySample(look_at((x, -0.2, 1.5), (x, 0, 0))) for x in (0.0, 0.1)])
    out = tmp_path / "shot.png"
    assert gui_cli.main(["fake.toml", "--trajectory", str(traj), "--screenshot", str(out)]) == 0
    assert QImage(str(out)).width() == 1600


def test_screenshot_errors_end_the_run_with_a_message(fake_engine, tmp_path, capsys):
    out = tmp_path / "shot.png"
    args = build_parser().parse_args(["gui", "fake.toml", "--variant", "chrome", "--screenshot", str(out)])
    with pytest.raises(ColorstationError, match="unknown variant 'chrome'"):
        args.func(args)
    assert not out.exists()
    assert colorstation_main(["gui", "fake.toml", "--size", "20x20", "--screenshot", str(out)]) == 2
    assert "--size '20x20' is too small" in capsys.readouterr().err


def test_screenshot_of_the_real_demo_scene(qapp, tmp_path):
    build_demo(tmp_path)
    scene = tmp_path / "measurements/demo/scene.toml"
    # the demo's lens at 0.4 × its resolution keeps the full-resolution solve quick
    text = scene.read_text().replace("resolution = [1400, 1050]", "resolution = [560, 420]")
    scene.write_text(
        text.replace(
            "fx = 1650.0, fy = 1650.0, cx = 699.5, cy = 524.5", "fx = 660.0, fy = 660.0, cx = 279.5, cy = 209.5"
        )
    )
    out = tmp_path / "main.png"
    assert (
        colorstation_main(
            [
                "gui",
                str(scene),
                "--variant",
                "sand",
                "--out-of-gamut",
                "black",
                "--screenshot",
                str(out),
                "--size",
                "1280x800",
            ]
        )
        == 0
    )
    pixels = _pixels(QImage(str(out))).reshape(-1, 3).astype(int)
    sand = np.array([184, 150, 111])  # sRGB of the variant's L*a*b* 64, 9, 26 (D50 → D65)
    assert np.sum(np.abs(pixels - sand).max(axis=1) <= 6) > 50_000  # the door in the 2D and 3D views
    assert np.sum(np.all(pixels == [255, 0, 200], axis=1)) > 100  # out-of-gamut outline


def test_an_exception_in_a_slot_is_reported_not_fatal(qtbot, capsys):
    window = gui_app.MainWindow(station_factory=lambda path: FakeStation(path))
    qtbot.addWidget(window)
    errors = []
    window.model.events.error.connect(errors.append)
    gui_cli._reporting_hook(window)(ValueError, ValueError("boom"), None)
    assert errors == ["internal error, see the terminal: ValueError: boom"]
    assert "ValueError: boom" in capsys.readouterr().err
    window.close()
