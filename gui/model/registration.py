"""Qt-free state of a cross-hair registration in the app (Projector → Register…).

The operator steps through the scene's ``[fiducials]``; for each the
cross-hair starts where the current lens and pose put the fiducial and is
moved onto it (1 px steps, 0.1 px fine steps) and placed. After every
placement the robust fit (colorstation.register.robust) runs again once six
points are placed: the pose (and, if asked, the lens), each point's residual
and the likely misplaced point. Fiducials not placed are check points: the
check mode marks where the fit puts them. :meth:`RegistrationSession.apply`
writes what ``colorstation register`` writes, plus the placements as a
points CSV, the pose into the scene's pose file and, when the scene's lens is
a file (``intrinsics = "FILE.json"``) and the lens was solved, the lens into it.
"""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np

from colorstation.errors import RegistrationError
from colorstation.geometry.camera import Intrinsics, distort_normalized, project_points, undistort_normalized
from colorstation.poses import Pose, save_pose
from colorstation.register.files import body_offsets, intrinsics_dict, report_dict, write_outputs
from colorstation.register.fit import MIN_POINTS_PER_FILE, PointSet
from colorstation.register.points import write_points
from colorstation.register.robust import Registration, register
from colorstation.validation.registration import registration_section, render_registration_html

FINE_STEP_PX = 0.1
STEP_PX = 1.0
CROSSHAIR_ARM = 0.06  # half-length of each arm in normalised image units (~100 px at f = 1700 px)


class RegistrationSession:
    """One registration pose of one projector.

    Parameters
    ----------
    scene : colorstation.scene.Scene
    projector : str
    pose : Pose, optional
        Where the projector is believed to be (default the scene's): the first
        guess of where each fiducial's cross-hair starts.
    label : str
        Stem of the files :meth:`apply` writes.
    """

    def __init__(self, scene, projector: str, pose: Pose | None = None, label: str = "register"):
        if projector not in scene.projectors:
            raise RegistrationError(f"no projector {projector!r}", file=scene.source, key="projector")
        if len(scene.fiducials) < MIN_POINTS_PER_FILE:
            raise RegistrationError(
                f"{len(scene.fiducials)} fiducials in the scene",
                file=scene.source,
                key="fiducials",
                expected=f"a [fiducials] table with at least {MIN_POINTS_PER_FILE} points NAME = [x, y, z]",
            )
        self.scene, self.projector, self.label = scene, projector, label
        spec = scene.projectors[projector]
        self.guess: Intrinsics = spec.intrinsics
        self.pose: Pose = pose or spec.pose
        self.fiducials: dict[str, np.ndarray] = {n: np.asarray(x, dtype=np.float64) for n, x in scene.fiducials.items()}
        self.names = tuple(self.fiducials)
        self.xyz = np.array([self.fiducials[n] for n in self.names])
        self.placed: dict[str, np.ndarray] = {}
        self.solve_intrinsics = False
        self.sigma_px = 0.4
        self.result: Registration | None = None
        self.current = 0
        self.crosshair = self.predicted(self.names[0])

    # -- the lens and pose in use -------------------------------------------------
    @property
    def intrinsics(self) -> Intrinsics:
        """The lens the cross-hair is drawn with: the fitted one once there is a fit."""
        return self.guess if self.result is None else self.result.fit.intrinsics

    @property
    def current_pose(self) -> Pose:
        return self.pose if self.result is None else self.result.fit.poses[0]

    def predicted(self, name: str) -> np.ndarray:
        """(2,) pixel where the current lens and pose put fiducial ``name``."""
        uv, _ = project_points(self.intrinsics, self.current_pose, self.fiducials[name][None])
        return uv[0] if np.all(np.isfinite(uv[0])) else np.array([self.guess.cx, self.guess.cy])

    def crosshair_lines(self, centre=None) -> tuple[np.ndarray, np.ndarray]:
        """The two arms (m, 2) px through ``centre``: straight lines on the object, so curved in
        the image by the lens's distortion (predistorted)."""
        intr = self.intrinsics
        u, v = self.crosshair if centre is None else centre
        x0, y0 = undistort_normalized(
            intr.distortion, np.array([(u - intr.cx) / intr.fx]), np.array([(v - intr.cy) / intr.fy])
        )
        t = np.linspace(-CROSSHAIR_ARM, CROSSHAIR_ARM, 41)
        arms = []
        for xs, ys in ((x0 + t, np.full_like(t, y0[0])), (np.full_like(t, x0[0]), y0 + t)):
            xd, yd = distort_normalized(intr.distortion, xs, ys)
            arms.append(np.column_stack([intr.fx * xd + intr.cx, intr.fy * yd + intr.cy]))
        return arms[0], arms[1]

    # -- placing ------------------------------------------------------------------
    @property
    def current_name(self) -> str:
        return self.names[self.current]

    def select(self, index: int) -> None:
        """Work on fiducial ``index``: the cross-hair goes to its placement, else its prediction."""
        self.current = int(index) % len(self.names)
        name = self.current_name
        self.crosshair = self.placed[name].copy() if name in self.placed else self.predicted(name)

    def add_fiducial(self, xyz, name: str | None = None) -> str:
        """Add a fiducial at ``xyz`` (3,) scene units (picked on the mesh in the 3D view) and work on it.

        ``name`` defaults to the first free ``pick01``, ``pick02``, …; a name already in use is refused.
        """
        if name is None:
            name = next(f"pick{k:02d}" for k in range(1, len(self.names) + 2) if f"pick{k:02d}" not in self.fiducials)
        if name in self.fiducials:
            raise RegistrationError(f"fiducial {name!r} exists", key="name", expected="a name not yet in the list")
        point = np.asarray(xyz, dtype=np.float64).reshape(3)
        self.fiducials[name] = point
        self.names += (name,)
        self.xyz = np.vstack([self.xyz, point])
        self.select(len(self.names) - 1)
        return name

    def move(self, du: float, dv: float) -> None:
        self.set_crosshair(self.crosshair + (du, dv))

    def set_crosshair(self, uv) -> None:
        """Move the cross-hair, kept inside the image."""
        intr = self.guess
        self.crosshair = np.clip(np.asarray(uv, dtype=np.float64), (0.0, 0.0), (intr.width - 1.0, intr.height - 1.0))

    def place(self) -> None:
        """Record the cross-hair for the current fiducial, refit, go to the next one not placed."""
        self.placed[self.current_name] = self.crosshair.copy()
        self.refit()
        for step in range(1, len(self.names) + 1):
            k = (self.current + step) % len(self.names)
            if self.names[k] not in self.placed:
                self.select(k)
                return

    def unplace(self, name: str) -> None:
        self.placed.pop(name, None)
        self.refit()

    def set_solve_intrinsics(self, on: bool) -> None:
        self.solve_intrinsics = bool(on)
        self.refit()

    def point_set(self) -> PointSet:
        names = [n for n in self.names if n in self.placed]
        return PointSet(
            self.label,
            tuple(names),
            np.array([self.placed[n] for n in names]).reshape(-1, 2),
            np.array([self.fiducials[n] for n in names]).reshape(-1, 3),
        )

    def refit(self) -> None:
        """The robust fit of the placements (None below six)."""
        if len(self.placed) < MIN_POINTS_PER_FILE:
            self.result = None
            return
        self.result = register(
            [self.point_set()], self.guess, solve_intrinsics=self.solve_intrinsics, sigma_px=self.sigma_px
        )

    # -- what the dialog shows ---------------------------------------------------
    def rows(self) -> list[dict]:
        """Per fiducial: name, placed (u, v) or None, residual px or None, used, check (not placed)."""
        verdicts = {} if self.result is None else {p.name: p for p in self.result.points}
        out = []
        for n in self.names:
            p = verdicts.get(n)
            out.append(
                {
                    "name": n,
                    "placed": None if n not in self.placed else tuple(self.placed[n]),
                    "residual_px": None if p is None else p.reprojection_px,
                    "used": None if p is None else p.used,
                    "check": n not in self.placed,
                }
            )
        return out

    def messages(self) -> list[str]:
        return [] if self.result is None else self.result.messages()

    def check_markers(self) -> list[tuple[str, np.ndarray]]:
        """(name, predicted pixel) of every fiducial not placed, under the current fit."""
        if self.result is None:
            return []
        return [(n, self.predicted(n)) for n in self.names if n not in self.placed]

    def summary(self) -> str:
        if self.result is None:
            return f"{len(self.placed)} of {len(self.names)} placed; the fit starts at {MIN_POINTS_PER_FILE}"
        used = [p for p in self.result.points if p.used]
        rms = float(np.sqrt(np.mean([p.reprojection_px**2 for p in used])))
        return f"{len(self.placed)} of {len(self.names)} placed, {len(used)} used, rms {rms:.2f} px"

    # -- apply ----------------------------------------------------------------------
    def scene_file(self, key: str) -> Path | None:
        """The file the scene names at ``projectors.NAME.<key>`` (``pose``; ``intrinsics`` when a lens file)."""
        data = tomllib.loads(Path(self.scene.source).read_text())
        rel = data.get("projectors", {}).get(self.projector, {}).get(key)
        return None if not isinstance(rel, str) else Path(self.scene.source).parent / rel

    def apply(self, out: Path | None = None, body_pose: Pose | None = None) -> dict[str, Path]:
        """Write the registration into ``out`` (default ``registration-NAME`` beside the scene), the
        pose into the scene's pose file and a solved lens into the scene's lens file if it has one
        (previous versions kept as ``.bak``); returns the paths written.

        ``body_pose``: the tracked target's pose while placing (scene units); its eq. 1
        target-to-projector transform is written as ``<label>.target_to_projector.json``.
        """
        if self.result is None:
            raise RegistrationError(
                f"{len(self.placed)} points placed", key="apply", expected=f"at least {MIN_POINTS_PER_FILE}"
            )
        out = Path(out) if out is not None else Path(self.scene.source).parent / f"registration-{self.projector}"
        s, reg = self.point_set(), self.result
        offsets = {} if body_pose is None else body_offsets(reg, [s], [body_pose])
        report = report_dict(
            reg,
            [s],
            projector=self.projector,
            scene=str(self.scene.source),
            solve_intrinsics=self.solve_intrinsics,
            placing_noise_px=self.sigma_px,
            units_scale=self.scene.units_scale,
            poses={s.label: f"{s.label}.pose.json"},
            offsets={label: f"{label}.target_to_projector.json" for label in offsets},
        )
        files = {f"{s.label}.pose.json": reg.fit.poses[0].to_dict(), "report.json": report}
        files.update({f"{label}.target_to_projector.json": o.to_dict() for label, o in offsets.items()})
        if self.solve_intrinsics:
            files["intrinsics.json"] = intrinsics_dict(reg.fit.intrinsics)
        files["registration.html"] = render_registration_html(registration_section(report, str(out / "report.json")))
        paths = {p.name: p for p in write_outputs(out, files)}
        write_points(out / f"{s.label}.csv", s.names, s.uv, s.xyz)
        paths[f"{s.label}.csv"] = out / f"{s.label}.csv"
        target = self.scene_file("pose")
        if target is not None:
            _backup(target)
            save_pose(reg.fit.poses[0], target)
            paths["scene pose"] = target
        lens = self.scene_file("intrinsics")
        if self.solve_intrinsics and lens is not None:
            _backup(lens)
            lens.write_text(json.dumps(intrinsics_dict(reg.fit.intrinsics), indent=2) + "\n")
            paths["scene lens"] = lens
        return paths


def _backup(path: Path) -> None:
    """Keep the previous version of a scene file as ``<name>.bak``."""
    if path.exists():
        shutil.copyfile(path, path.with_name(path.name + ".bak"))
