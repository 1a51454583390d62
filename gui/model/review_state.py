"""The state a review shows: each projector's :class:`ProjectorState` (pose, frames, which frame is
on screen) and the :class:`DisplaySettings` the views share; :class:`gui.model.review.StationModel`
owns and updates them. Qt-free.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from colorstation.errors import ColorstationError
from colorstation.poses import Pose
from gui.model.events import Events, RateMeter
from gui.model.imaging import DEFAULT_DE_MAX, DISPLAY_MODES
from gui.model.jobs import SolvedFrame, SolveJob

# preview: the live overlay, each projector alone at the preview scale; split: the pair solved
# together at the preview scale; full: the projector image at full resolution (the pair together
# while the split is on)
KINDS = ("preview", "split", "full")
# while a projector of the pair moves, a split frame this much older (pose time) than the current
# poses still beats the projector alone: the overlap colours are right, the image a split solve behind
SPLIT_LAG_S = 1.0


@dataclass
class ProjectorState:
    """What the station knows about one projector. Set by the model: ``partner``, the other
    projector's state while the two are split (else None); ``matches_settings(job)``, whether
    a job has the current scene, variant, options and scale; ``frozen``, the frames on
    screen ("display", "overlay") when tracking was lost, kept while it is."""

    name: str
    scene_pose: Pose
    pose: Pose
    tracked_body: int | None
    source: str = "scene"
    pose_stamp: float = 0.0
    tracking_lost: bool = False
    frames: dict[str, SolvedFrame] = field(default_factory=dict)
    rates: dict[str, RateMeter] = field(default_factory=lambda: {k: RateMeter() for k in KINDS})
    latency_ms: dict[str, float] = field(default_factory=dict)
    partner: ProjectorState | None = field(default=None, repr=False)
    matches_settings: Callable[[SolveJob], bool] = field(default=lambda job: True, repr=False)
    frozen: dict[str, SolvedFrame | None] = field(default_factory=dict, repr=False)

    def split_frame(self, kind: str) -> SolvedFrame | None:
        """The pair-solved frame of ``kind`` ("split" or "full") if it shows the current state:
        solved for this pair with this projector's and the partner's current poses and the
        current settings; else None."""
        return self._pair_frame(
            kind, lambda job: job.pose_stamp == self.pose_stamp and job.partner_stamp == self.partner.pose_stamp
        )

    def following_split(self) -> SolvedFrame | None:
        """While the pair moves: the newest preview-scale split (one solved at a reduced scale
        included) of the current settings whose poses are at most :data:`SPLIT_LAG_S` older
        than this projector's and the partner's current poses; else None."""
        return self._pair_frame(
            "split",
            lambda job: (
                self.pose_stamp - job.pose_stamp <= SPLIT_LAG_S
                and self.partner.pose_stamp - job.partner_stamp <= SPLIT_LAG_S
            ),
        )

    def _pair_frame(self, kind: str, poses_fit) -> SolvedFrame | None:
        """The frame of ``kind`` if a pair solved it, ``poses_fit(job)`` and the settings match."""
        solved = self.frames.get(kind)
        if solved is None or self.partner is None:
            return None
        job = solved.job
        return solved if job.pair is not None and poses_fit(job) and self.matches_settings(job) else None

    def moving_split_follows(self) -> bool:
        """Whether the split on screen follows the motion at a moving scale (the split thread keeps up)."""
        solved = self.following_split()
        return solved is not None and solved.job.moving

    def display_frame(self) -> SolvedFrame | None:
        """The frame to show. Split with a partner: the current full-resolution split, else the
        current preview-scale split, else the split following the motion
        (:meth:`following_split`), else the preview. Alone: full resolution when it is as new
        as the preview. While tracking is lost: the frame shown when it was lost."""
        if self.tracking_lost and "display" in self.frozen:
            return self.frozen["display"]
        preview = self.frames.get("preview")
        if self.partner is not None:
            return self.split_frame("full") or self.split_frame("split") or self.following_split() or preview
        full = self.frames.get("full")
        if (
            full is not None
            and full.job.pair is None
            and (preview is None or full.job.pose_stamp >= preview.job.pose_stamp)
        ):
            return full
        return preview

    def status(self) -> str:
        """ "tracking lost", "solving" (nothing to show yet), "live" (trajectory or tracking) or "ready"."""
        if self.tracking_lost:
            return "tracking lost"
        if self.display_frame() is None:
            return "solving"
        return "live" if self.source in ("trajectory", "tracking") else "ready"

    def overlay_frame(self) -> SolvedFrame | None:
        """The preview-scale frame (the 3D view's): the current split, else the preview."""
        if self.tracking_lost and "overlay" in self.frozen:
            return self.frozen["overlay"]
        return self.split_frame("split") or self.following_split() or self.frames.get("preview") or self.display_frame()

    def moving_note(self, solved: SolvedFrame | None = None) -> str | None:
        """What a split frame (default: the one on screen) shows while the pair moves, for labels:
        "moving 0.13× · 80 ms behind" (solved at a reduced scale, its poses that much older than
        the current ones), "80 ms behind"; None for a current split at full quality or a frame alone."""
        solved = self.display_frame() if solved is None else solved
        if solved is None or solved.job.pair is None or self.partner is None:
            return None
        job = solved.job
        behind_ms = 1e3 * max(self.pose_stamp - job.pose_stamp, self.partner.pose_stamp - job.partner_stamp)
        notes = [f"moving {job.scale:.2g}×"] if job.moving else []
        if behind_ms >= 0.5:
            notes.append(f"{behind_ms:.0f} ms behind")
        return " · ".join(notes) or None

    def split_pending(self) -> bool:
        """Split with a partner, but no current split frame on screen yet (a pair job is on its way)."""
        if self.partner is None or self.tracking_lost:
            return False
        shown = self.display_frame()
        return shown is None or shown.job.pair is None


class DisplaySettings:
    """How frames are shown (shared by the 2D and 3D views). Events: ``mode`` (mode),
    ``overlay`` (bool), ``de_max`` (ΔE at the top of the heat-map scale)."""

    MODES = tuple(DISPLAY_MODES)

    def __init__(self, mode: str = "appearance", overlay: bool = True, de_max: float = DEFAULT_DE_MAX):
        self.events = Events("mode", "overlay", "de_max")
        self.mode, self.overlay, self.de_max = mode, overlay, de_max

    def set_mode(self, mode: str) -> None:
        if mode not in self.MODES:
            raise ColorstationError(f"unknown display mode {mode!r}", expected=" | ".join(self.MODES))
        if mode != self.mode:
            self.mode = mode
            self.events.mode.emit(mode)

    def set_overlay(self, on: bool) -> None:
        if bool(on) != self.overlay:
            self.overlay = bool(on)
            self.events.overlay.emit(self.overlay)

    def set_de_max(self, de_max: float) -> None:
        if not de_max > 0:
            raise ColorstationError(f"ΔE scale {de_max}", expected="a ΔE > 0")
        if de_max != self.de_max:
            self.de_max = float(de_max)
            self.events.de_max.emit(self.de_max)
