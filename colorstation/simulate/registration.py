"""Simulated cross-hair registration: a true lens, true poses, placing noise, misplaced points.

A mock-up surface (a car side's curvature, about 1.6 × 0.8 m with 0.25 m of
depth), fiducials and check points on it, projectors 1.6–2.2 m away, and the
pixels an operator would record: the true projection of each fiducial plus
Gaussian placing noise (σ px per axis), and some points placed on the wrong
spot (a jump of 8–25 px). :func:`landing_error` measures, for check points the
fit never saw, where content drawn at the fitted projection lands on the
surface when the true projector shows it.

World frame: metres, z up, the mock-up faces −y (colorstation.simulate.demo_scene).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colorstation.geometry.camera import Intrinsics, pixel_rays, project_points
from colorstation.io.scene_toml import write_scene_toml
from colorstation.poses import Pose, look_at, save_pose
from colorstation.register.fit import PointSet
from colorstation.register.points import write_points

# A 1400×1050 projector with lens shift and moderate barrel distortion.
TRUE_LENS = Intrinsics(1400, 1050, 1710.0, 1702.0, 712.3, 548.9, (-0.085, 0.11, 0.0011, -0.0007, -0.04))
EDGE_PX = 40  # fiducials an operator can reach stay this far inside the image
MISPLACE_PX = (8.0, 25.0)
MIN_COS_INCIDENCE = 0.5


def surface_y(x, z):
    """Depth y (m) of the mock-up at (x, z): a bulging side, lower sill tucked in."""
    return 0.18 * (x / 0.8) ** 2 + 0.22 * ((z - 0.2) / 0.45) ** 2 - 0.05 * np.sin(2.5 * x)


def surface_normal(x, z):
    """Unit normals (n, 3) of :func:`surface_y`, facing −y (the room)."""
    dydx = 0.36 * x / 0.64 - 0.125 * np.cos(2.5 * x)
    dydz = 0.44 * (z - 0.2) / 0.45**2
    n = np.column_stack([dydx, -np.ones_like(x), dydz])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def surface_points(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n random points (n, 3) on the mock-up and their normals (n, 3)."""
    x = rng.uniform(-0.8, 0.8, n)
    z = rng.uniform(-0.25, 0.65, n)
    return np.column_stack([x, surface_y(x, z), z]), surface_normal(x, z)


@dataclass(frozen=True)
class SimulatedRegistration:
    """One simulated registration session.

    Attributes
    ----------
    lens : Intrinsics
        The true lens.
    guess : Intrinsics
        What the scene believes (nominal data sheet values).
    poses : list of Pose
        True projector pose per points file.
    sets : list of PointSet
        The recorded placements, one per pose.
    misplaced : list of (label, name)
        The placements that are on the wrong spot.
    checks : list of ((m, 3), (m, 3))
        Per pose: check points the fit does not see, and their normals.
    """

    lens: Intrinsics
    guess: Intrinsics
    poses: list
    sets: list
    misplaced: list
    checks: list


def _spread(uv: np.ndarray, k: int) -> np.ndarray:
    """Indices of k points spread over the image (farthest-point sampling from the centre)."""
    chosen = [int(np.argmin(np.linalg.norm(uv - uv.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(uv - uv[chosen[0]], axis=1)
    while len(chosen) < k:
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(uv - uv[nxt], axis=1))
    return np.array(chosen)


def simulate_registration(
    seed: int = 0,
    *,
    n_files: int = 2,
    n_points: int = 16,
    n_checks: int = 40,
    noise_px: float = 0.4,
    n_misplaced: int = 1,
    lens: Intrinsics = TRUE_LENS,
    guess: Intrinsics | None = None,
) -> SimulatedRegistration:
    """Simulate ``n_files`` placements of ``n_points`` fiducials each.

    Poses: 1.6–2.2 m throw, aimed near the mock-up's centre from ±25° sideways
    and ±15° in height. ``n_misplaced`` points of the first file are placed
    8–25 px off. ``guess`` defaults to a data-sheet lens: focal length 2 %
    off, principal point 8 px off, no distortion.
    """
    rng = np.random.default_rng(seed)
    guess = guess or Intrinsics(
        lens.width, lens.height, lens.fx * 1.02, lens.fx * 1.02, lens.cx + 8.0, lens.cy - 8.0, (0.0,) * 5
    )
    poses, sets, misplaced, checks = [], [], [], []
    for f in range(n_files):
        throw = rng.uniform(1.6, 2.2)
        yaw, pitch = np.radians(rng.uniform(-25, 25)), np.radians(rng.uniform(-15, 15))
        aim = np.array([rng.uniform(-0.1, 0.1), 0.1, rng.uniform(0.1, 0.3)])
        position = aim + throw * np.array([np.sin(yaw) * np.cos(pitch), -np.cos(yaw) * np.cos(pitch), np.sin(pitch)])
        pose = look_at(position, aim)
        xyz, normal = surface_points(rng, 4000)
        uv, depth = project_points(lens, pose, xyz)
        # the projector must light the point well (an operator cannot aim at a grazing
        # spot, nor does a reviewer judge one) and reach it inside the image
        to_lens = pose.position - xyz
        facing = np.einsum("ij,ij->i", normal, to_lens) > MIN_COS_INCIDENCE * np.linalg.norm(to_lens, axis=1)
        inside = (
            (depth > 0)
            & facing
            & (uv[:, 0] > EDGE_PX)
            & (uv[:, 0] < lens.width - 1 - EDGE_PX)
            & (uv[:, 1] > EDGE_PX)
            & (uv[:, 1] < lens.height - 1 - EDGE_PX)
        )
        xyz, normal, uv = xyz[inside], normal[inside], uv[inside]
        pick = _spread(uv, n_points)
        rest = np.setdiff1d(np.arange(len(xyz)), pick)
        check = rng.choice(rest, size=min(n_checks, rest.size), replace=False)
        placed = uv[pick] + rng.normal(0.0, noise_px, (n_points, 2))
        label = f"pose{f + 1}"
        names = tuple(f"f{f * n_points + k:02d}" for k in range(n_points))
        if f == 0:
            for k in rng.choice(n_points, size=n_misplaced, replace=False):
                angle = rng.uniform(0, 2 * np.pi)
                placed[k] += rng.uniform(*MISPLACE_PX) * np.array([np.cos(angle), np.sin(angle)])
                misplaced.append((label, names[k]))
        poses.append(pose)
        sets.append(PointSet(label, names, placed, xyz[pick]))
        checks.append((xyz[check], normal[check]))
    return SimulatedRegistration(lens, guess, poses, sets, misplaced, checks)


def landing_error(
    true_lens: Intrinsics, true_pose: Pose, fitted_lens: Intrinsics, fitted_pose: Pose, points, normals
) -> np.ndarray:
    """Distance (m, (m,)) between check points and where content drawn for them lands.

    Content for point X is drawn at the fitted projection of X; the true
    projector sends that pixel along its true ray, which meets the surface's
    tangent plane at X (normal (m, 3)) at the landing point.
    """
    points = np.asarray(points, dtype=np.float64)
    uv, _ = project_points(fitted_lens, fitted_pose, points)
    origins, directions = pixel_rays(true_lens, true_pose, uv)
    t = np.einsum("ij,ij->i", points - origins, normals) / np.einsum("ij,ij->i", directions, normals)
    landed = origins + t[:, None] * directions
    return np.linalg.norm(landed - points, axis=1)


def mockup_obj(path: Path, n: int = 48) -> None:
    """Write the mock-up surface as a triangulated OBJ grid (m, vertex normals facing −y)."""
    x, z = np.meshgrid(np.linspace(-0.9, 0.9, n + 1), np.linspace(-0.35, 0.75, n + 1), indexing="ij")
    x, z = x.ravel(), z.ravel()
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in zip(x, surface_y(x, z), z, strict=True)]
    lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in surface_normal(x, z)]
    lines.append("g mockup")
    for i in range(n):
        for k in range(n):
            a, b, c, d = i * (n + 1) + k + 1, (i + 1) * (n + 1) + k + 1, (i + 1) * (n + 1) + k + 2, i * (n + 1) + k + 2
            lines += [f"f {a}//{a} {b}//{b} {c}//{c}", f"f {a}//{a} {c}//{c} {d}//{d}"]
    path.write_text("\n".join(lines) + "\n")


def write_case(directory: str | Path, sim: SimulatedRegistration, scene_lens: Intrinsics | None = None) -> dict:
    """Write a scene (lens ``scene_lens``, default the simulation's guess), its mock-up and one
    points CSV per pose into ``directory``; returns ``{"scene": path, "points": [paths]}``.

    The scene's ``[fiducials]`` table lists every fiducial at its true position;
    its projector ``main`` has no LUT file yet (load it with ``require_measurements=False``).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    lens = scene_lens or sim.guess
    mockup_obj(directory / "mockup.obj")
    (directory / "grey.csv").write_text("wavelength_nm,value\n380,0.5\n780,0.5\n")
    save_pose(sim.poses[0], directory / "pose.json")
    points = []
    for s in sim.sets:
        points.append(directory / f"{s.label}.csv")
        write_points(points[-1], s.names, s.uv, s.xyz)
    scene = {
        "name": "simulated registration",
        "units": "m",
        "mesh": {"path": "mockup.obj"},
        "materials": {"clay": {"reflectance": "grey.csv", "faces": "all"}},
        "design": {"illuminant": "D50", "illuminance": 150.0},
        "projectors": {
            "main": {
                "resolution": [lens.width, lens.height],
                "intrinsics": {k: float(getattr(lens, k)) for k in ("fx", "fy", "cx", "cy")},
                "distortion": [float(d) for d in lens.distortion],
                "measurement": "main.ti3",
                "measurement_surface": {"distance": 1.5, "cos_incidence": 1.0, "reflectance": "grey.csv"},
                "pose": "pose.json",
            }
        },
        "variants": {"grey": {"clay": {"lab": [60.0, 0.0, 0.0]}}},
        "fiducials": {n: [float(v) for v in p] for s in sim.sets for n, p in zip(s.names, s.xyz, strict=True)},
    }
    write_scene_toml(directory / "scene.toml", scene)
    return {"scene": directory / "scene.toml", "points": points}


def accuracy(seeds, *, n_files: int, solve_intrinsics: bool) -> dict:
    """Landing error (mm) at the check points of simulated sessions, robust vs plain least squares.

    Returns ``{"robust": (mean, worst session mean, max), "plain": (…), "found": misplaced points
    named correctly / sessions}``; plain fits every placement with all lens terms (or none).
    """
    from colorstation.register.fit import LENS_TERMS, fit
    from colorstation.register.robust import register

    rows = {"robust": [], "plain": []}
    found = 0
    for seed in seeds:
        sim = simulate_registration(seed, n_files=n_files)
        lens = sim.guess if solve_intrinsics else sim.lens
        reg = register(sim.sets, lens, solve_intrinsics=solve_intrinsics)
        found += {(p.file, p.name) for p in reg.misplaced} == set(sim.misplaced)
        plain = fit(sim.sets, lens, LENS_TERMS if solve_intrinsics else ())
        for key, f in (("robust", reg.fit), ("plain", plain)):
            mm = np.concatenate(
                [
                    landing_error(sim.lens, sim.poses[i], f.intrinsics, f.poses[i], *sim.checks[i])
                    for i in range(n_files)
                ]
            )
            rows[key].append((mm.mean() * 1e3, mm.max() * 1e3))
    out = {
        k: (float(np.mean([r[0] for r in v])), float(max(r[0] for r in v)), float(max(r[1] for r in v)))
        for k, v in rows.items()
    }
    out["found"] = f"{found}/{len(seeds)}"
    return out


def main() -> None:
    """Print the landing-error table of docs/registration.md (20 seeds per case)."""
    print("case                          robust mean / worst mean / max mm   plain mean / worst mean / max mm   found")
    for solve in (False, True):
        for n_files in (1, 2, 3):
            a = accuracy(range(20), n_files=n_files, solve_intrinsics=solve)
            r, p = a["robust"], a["plain"]
            case = f"{'lens solved' if solve else 'scene lens'}, {n_files} file(s)"
            robust = f"{r[0]:5.2f} / {r[1]:5.2f} / {r[2]:5.2f}"
            plain = f"{p[0]:5.2f} / {p[1]:5.2f} / {p[2]:6.2f}"
            print(f"{case:<29} {robust}{'':17}{plain}{'':11}{a['found']}")


if __name__ == "__main__":
    main()
