"""`colorstation compensate` writes the output contract of docs/formats.md."""

import json
import struct
import zlib

import numpy as np
import pytest
from PIL import Image
from scene_factory import build_scene

from colorstation.cli import main


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = build_scene(tmp_path_factory.mktemp("cli"), grid=6)
    # far enough that the 2 m panel does not fill the image
    (path.parent / "pose.json").write_text(
        json.dumps({"rotation": [[1, 0, 0], [0, -1, 0], [0, 0, -1]], "position": [0.0, 0.0, 3.0]})
    )
    return path


def read_png16(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    w, h, depth, colour_type = header[:4]
    assert depth == 16 and colour_type == 2
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + w * 6)
    assert np.all(raw[:, 0] == 0)
    return raw[:, 1:].copy().view(">u2").reshape(h, w, 3)


def test_compensate_writes_every_output(tmp_path, scene, capsys):
    out = tmp_path / "out"
    code = main(
        [
            "compensate",
            str(scene),
            "--variant",
            "sand",
            "--lightness-offset",
            "5",
            "--out",
            str(out),
            "--out-of-gamut",
            "clip",
        ]
    )
    assert code == 0
    rgb = np.load(out / "main.rgb.npy")
    assert rgb.dtype == np.float32 and rgb.shape == (1050, 1400, 3)
    on = ~np.isnan(rgb[..., 0])
    assert on.any() and (~on).any()
    assert np.nanmin(rgb) >= 0 and np.nanmax(rgb) <= 1
    png = read_png16(out / "main.rgb.png")
    assert np.array_equal(png[on], np.round(rgb[on] * 65535).astype(np.uint16))
    assert np.all(png[~on] == 0)
    mask = np.asarray(Image.open(out / "main.mask.png"))
    assert mask.dtype == np.uint8 and mask.shape == (1050, 1400)
    assert set(np.unique(mask)) <= {0, 1, 2}
    assert np.array_equal(mask > 0, on)
    de = np.load(out / "main.de.npy")
    assert np.all(de[mask == 1] == 0) and np.all(de[mask == 2] > 0) and np.all(np.isnan(de[mask == 0]))
    stats = json.loads((out / "stats.json").read_text())
    s = stats["projectors"]["main"]
    assert s["pixels"]["in_gamut"] == int(np.sum(mask == 1))
    assert s["pixels"]["out_of_gamut"] == int(np.sum(mask == 2))
    assert 0 < s["in_gamut_fraction"] < 1
    assert s["fallback_delta_E"]["max"] >= s["fallback_delta_E"]["p95"] >= 0
    assert {"raycast", "invert", "solve_total", "write"} <= set(s["timings_ms"])
    assert "in gamut" in capsys.readouterr().out


def test_pose_override_changes_the_image(tmp_path, scene):
    pose = tmp_path / "p.json"
    pose.write_text(json.dumps({"rotation": [[1, 0, 0], [0, -1, 0], [0, 0, -1]], "position": [0.8, 0.0, 2.5]}))
    assert (
        main(["compensate", str(scene), "--variant", "sand", "--pose", f"main={pose}", "--out", str(tmp_path / "a")])
        == 0
    )
    assert main(["compensate", str(scene), "--variant", "sand", "--out", str(tmp_path / "b")]) == 0
    a = np.load(tmp_path / "a" / "main.rgb.npy")
    b = np.load(tmp_path / "b" / "main.rgb.npy")
    assert not np.array_equal(np.isnan(a), np.isnan(b))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--variant", "nope"], "unknown variant"),
        (["--variant", "sand", "--projector", "left"], "unknown projector"),
        (["--variant", "sand", "--pose", "main"], "NAME=POSE.json"),
    ],
)
def test_bad_arguments_give_a_clear_error(tmp_path, scene, capsys, argv, message):
    code = main(["compensate", str(scene), "--out", str(tmp_path / "o")] + argv)
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_missing_scene_file(tmp_path, capsys):
    assert main(["compensate", str(tmp_path / "none.toml"), "--variant", "x", "--out", str(tmp_path)]) == 2
    assert "none.toml" in capsys.readouterr().err
