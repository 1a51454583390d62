"""`colorstation compensate` on a projector that falls off across its image, through the CLI only:
with the scene's uniformity file the drive images reproduce the colours across the whole image."""

import numpy as np
import pytest
from falloff_factory import build_falloff_scene, falloff_projector, truth_Lab

from colorstation.cli import main
from colorstation.colorimetry import Lab_to_XYZ, XYZ_to_Lab, delta_E
from colorstation.geometry.camera import pixel_rays
from colorstation.scene import load_scene

STEP = 7  # every 7th pixel of the full image
DESIRED = {"clay": (55.0, 6.0, 18.0), "primer": (60.0, -4.0, 8.0)}  # scene_factory's "sand"


@pytest.fixture(scope="module")
def projector():
    return falloff_projector()


def on_the_panel(scene, pixels):
    """Hit points on the panel z = 0 and material index of pixels (n, 2), by the analytic plane."""
    spec = scene.projectors["main"]
    origins, directions = pixel_rays(spec.intrinsics, spec.pose, pixels)
    t = -origins[:, 2] / directions[:, 2]
    point = origins + t[:, None] * directions
    material = np.where(point[:, 0] < 0, scene.material_names.index("clay"), scene.material_names.index("primer"))
    return point, material, spec.pose.position


def compensate(tmp_path, projector, with_file):
    path = build_falloff_scene(tmp_path / "scene", projector, with_file=with_file)
    out = tmp_path / "out"
    assert main(["compensate", str(path), "--variant", "sand", "--out", str(out)]) == 0
    return load_scene(path), np.load(out / "main.rgb.npy"), np.load(out / "main.de.npy")


def errors(scene, projector, rgb, de):
    h, w = rgb.shape[:2]
    v, u = np.mgrid[0:h:STEP, 0:w:STEP]
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
    point, material, eye = on_the_panel(scene, pixels)
    keep = (np.abs(point[:, 0]) > 0.01) & (de[v.ravel(), u.ravel()] == 0)  # in gamut, off the seam
    pixels, point, material = pixels[keep], point[keep], material[keep]
    drive = rgb[pixels[:, 1].astype(int), pixels[:, 0].astype(int)].astype(np.float64)
    Lab = truth_Lab(scene, projector, drive, pixels, point, eye, material)
    desired = np.array([DESIRED[scene.material_names[k]] for k in material])
    pixel_dE = delta_E(Lab, desired)
    XYZ_n = scene.white.XYZ_n
    spots = []
    for cv in np.linspace(40, h - 41, 5):
        for cu in np.linspace(40, w - 41, 5):
            inside = (np.abs(pixels[:, 0] - cu) <= 20) & (np.abs(pixels[:, 1] - cv) <= 20)
            if inside.sum() < 10 or np.unique(material[inside]).size > 1:
                continue
            mean = XYZ_to_Lab(Lab_to_XYZ(Lab[inside], XYZ_n).mean(axis=0), XYZ_n)
            spots.append(delta_E(mean, desired[inside][0]))
    return pixel_dE, np.array(spots)


def test_compensate_with_the_uniformity_file_reproduces_colours_across_the_image(tmp_path, projector):
    scene, rgb, de = compensate(tmp_path, projector, with_file=True)
    pixel, spots = errors(scene, projector, rgb, de)
    assert pixel.size > 20000 and spots.size >= 15
    assert spots.mean() <= 0.15 and spots.max() <= 0.6
    assert np.percentile(pixel, 99) <= 0.6
