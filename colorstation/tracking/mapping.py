"""Tracked body → projector pose: the scene's ``tracking.body``, eq. 2, mm → scene units.

The tracker's room frame is taken to be the scene's world frame (the
tracking system is registered to the mock-up; ``target_to_projector`` is
computed in that frame with eq. 1, ``colorstation calibrate target``).
DTrack positions are in mm; the scene's ``units_scale`` is metres per scene
unit, so a position in scene units is ``s_mm · 10⁻³ / units_scale``.
"""

from __future__ import annotations

from dataclasses import dataclass

from colorstation.errors import TrackingError
from colorstation.poses import Pose, projector_from_target
from colorstation.tracking.dtrack import Body6D, DTrackFrame
from colorstation.tracking.receiver import DTrackReceiver

MM_PER_M = 1000.0


@dataclass(frozen=True)
class ProjectorTrack:
    """A projector pose derived from one tracked body.

    Attributes
    ----------
    projector : str
        Projector name in the scene.
    body : int
        DTrack body id.
    quality : float
        Tracking quality 0…1.
    pose : Pose
        Projector pose ``R_P'``, ``C_P'`` (eq. 2), scene units.
    frame : int or None
        DTrack frame counter.
    ts : float or None
        DTrack timestamp, s.
    received : float or None
        Receive time on the receiver's clock, s (None when mapped from a bare frame).
    lost : bool
        True when the pose is older than the receiver's ``lost_after``; the
        pose is then the last one seen (freeze the image, mark it lost).
    """

    projector: str
    body: int
    quality: float
    pose: Pose
    frame: int | None
    ts: float | None
    received: float | None = None
    lost: bool = False


class BodyMapping:
    """Which tracked body moves which projector, and how (eq. 2).

    Parameters
    ----------
    offsets : dict[str, tuple[int, Pose]]
        Projector name → (body id, ``target_to_projector`` pose in scene units).
    units_scale : float
        Metres per scene unit (1 or 0.001).
    """

    def __init__(self, offsets: dict[str, tuple[int, Pose]], units_scale: float):
        if not units_scale > 0:
            raise TrackingError(f"units_scale = {units_scale}", key="units_scale", expected="metres per scene unit > 0")
        self.offsets = dict(offsets)
        self.units_scale = float(units_scale)

    @classmethod
    def from_scene(cls, scene) -> BodyMapping:
        """Build the mapping from a :class:`colorstation.scene.Scene` (projectors
        whose ``tracking`` is None are static and left out)."""
        offsets = {
            name: (spec.tracking.body, spec.tracking.target_to_projector)
            for name, spec in scene.projectors.items()
            if spec.tracking is not None
        }
        return cls(offsets, scene.units_scale)

    @property
    def projectors(self) -> tuple[str, ...]:
        """Names of the tracked projectors, in scene order."""
        return tuple(self.offsets)

    def target_pose(self, body: Body6D) -> Pose:
        """The tracked target's pose ``R_Tar'``, ``C_Tar'`` in scene units."""
        return Pose(body.rotation, body.position_mm / MM_PER_M / self.units_scale)

    def projector_pose(self, projector: str, body: Body6D) -> Pose:
        """Eq. 2 for one projector: ``R_P' = R_Tar' R_Tar→P``, ``C_P' = C_Tar' + R_Tar' C_Tar→P``."""
        return projector_from_target(self.target_pose(body), self.offsets[projector][1])

    def map_frame(self, frame: DTrackFrame) -> list[ProjectorTrack]:
        """Poses of the projectors whose body is tracked in ``frame``, in scene order."""
        tracks = []
        for name, (body_id, _) in self.offsets.items():
            body = frame.bodies.get(body_id)
            if body is not None:
                tracks.append(
                    ProjectorTrack(name, body_id, body.quality, self.projector_pose(name, body), frame.frame, frame.ts)
                )
        return tracks

    def current(self, receiver: DTrackReceiver, now: float | None = None) -> dict[str, ProjectorTrack | None]:
        """Latest pose of every tracked projector from a running receiver.

        None where the body was never tracked; otherwise the newest pose,
        with ``lost`` set when it is older than ``receiver.lost_after``.
        """
        result: dict[str, ProjectorTrack | None] = {}
        for name, (body_id, _) in self.offsets.items():
            sample = receiver.latest(body_id)
            if sample is None:
                result[name] = None
                continue
            result[name] = ProjectorTrack(
                name,
                body_id,
                sample.body.quality,
                self.projector_pose(name, sample.body),
                sample.frame,
                sample.ts,
                sample.received,
                receiver.is_lost(body_id, now),
            )
        return result
