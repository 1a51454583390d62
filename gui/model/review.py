"""Qt-free station state: scene, variant, solve options, split, poses, latest frames, rates.

The model holds what the designer has chosen and what the workers have
solved; it never imports Qt. Each change is announced on an :class:`Event`
of ``model.events`` (napari style: one event per field, callbacks get the
new value or the projector name; gui.model.events). Widgets listen; the application connects
``events.request`` to its solve workers. The jobs and frames themselves
are in :mod:`gui.model.jobs`; each projector's state and the display settings in
:mod:`gui.model.review_state`.

Clocks are ``time.monotonic`` seconds unless a test passes its own.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

from colorstation.errors import ColorstationError
from colorstation.poses import Pose
from colorstation.solve.frame import SolveOptions
from gui.model.events import Events
from gui.model.jobs import PairJob, SolvedFrame, SolveJob, choose_pair, pair_note
from gui.model.review_state import KINDS, DisplaySettings, ProjectorState

__all__ = ["DEFAULT_PREVIEW_SCALE", "KINDS", "POSE_SOURCES", "PREVIEW_SCALES", "DisplaySettings", "StationModel"]

POSE_SOURCES = ("scene", "manual", "trajectory", "tracking")
PAIR_KINDS = ("split", "full")
DEFAULT_PREVIEW_SCALE = 0.25  # 350 × 262 for the demo's 1400 × 1050: ≥ 20 fps on 2 cores
PREVIEW_SCALES = (0.2, 0.5)  # range offered in the UI


class StationModel:
    """The review session. Events (callback arguments in brackets):

    ``station`` (station) a scene was loaded · ``variant`` (name) ·
    ``options`` (SolveOptions) · ``preview_scale`` (scale) ·
    ``pose`` (projector) · ``source`` (projector) · ``tracking`` (projector)
    lost/regained · ``frame`` (projector, kind) a solved frame was accepted ·
    ``request`` (projector) its image no longer matches the state ·
    ``split`` (bool) the split setting · ``error`` (message).

    With ``split`` on (the default) the first two projectors (:attr:`split_pair`)
    are solved together where they overlap: their "split" and "full" jobs are
    one :class:`PairJob` each; the live "preview" stays one projector alone. A
    "split" frame the split thread solved at a reduced scale while the pose moved
    (``job.moving``) is accepted like one at the preview scale (gui.model.pacing).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.events = Events(
            "station",
            "variant",
            "options",
            "preview_scale",
            "pose",
            "source",
            "tracking",
            "frame",
            "request",
            "split",
            "error",
        )
        self.station = None
        self.variant: str | None = None
        self.options = SolveOptions()  # black out of gamut (paper, engine default)
        self.preview_scale = DEFAULT_PREVIEW_SCALE
        self.split = True  # applies when the scene has two projectors or more
        self.projectors: dict[str, ProjectorState] = {}

    @property
    def scene(self):
        return None if self.station is None else self.station.scene

    @property
    def split_pair(self) -> tuple[str, str] | None:
        """(leader, follower) solved together, or None (split off, or fewer than two projectors)."""
        return choose_pair(self.projectors) if self.split else None

    def split_note(self) -> str | None:
        """A warning while the split leaves projectors out (more than two), else None."""
        return pair_note(self.projectors) if self.split else None

    def set_station(self, station, variant: str | None = None) -> None:
        """Take a loaded :class:`colorstation.station.Station`; poses reset to the scene's."""
        scene = station.scene
        if not scene.variants:
            raise ColorstationError("the scene has no variants", file=scene.source, key="variants")
        if variant is not None and variant not in scene.variants:
            raise ColorstationError(
                f"unknown variant {variant!r}",
                file=scene.source,
                key="variants",
                expected=f"one of {sorted(scene.variants)}",
            )
        self.station = station
        self.variant = variant or (self.variant if self.variant in scene.variants else next(iter(scene.variants)))
        now = self.clock()
        self.projectors = {
            name: ProjectorState(
                name,
                spec.pose,
                spec.pose,
                None if spec.tracking is None else spec.tracking.body,
                pose_stamp=now,
                matches_settings=self._matches_settings,
            )
            for name, spec in scene.projectors.items()
        }
        self._link_pair()
        self.events.station.emit(station)
        self._request_all()

    def set_room(self, station) -> None:
        """Take the same scene under another room light (``Station.under_room``): poses, variant and
        split stay; every projector is solved again (frames of the old station are stale)."""
        if self.station is None or station.scene.source != self.scene.source:
            raise ColorstationError("no scene, or another scene", key="station", expected="the open scene re-lit")
        if station is not self.station:
            self.station = station
            self._request_all()

    def set_variant(self, variant: str) -> None:
        if self.scene is None or variant not in self.scene.variants:
            raise ColorstationError(f"unknown variant {variant!r}", key="variant", expected="a variant of the scene")
        if variant != self.variant:
            self.variant = variant
            self.events.variant.emit(variant)
            self._request_all()

    def set_options(self, **changes) -> None:
        """Change SolveOptions fields (``out_of_gamut``, ``lightness_scale`` …); validated."""
        options = replace(self.options, **changes)
        if options != self.options:
            self.options = options
            self.events.options.emit(options)
            self._request_all()

    def set_preview_scale(self, scale: float) -> None:
        lo, hi = PREVIEW_SCALES
        if not lo <= scale <= hi:
            raise ColorstationError(f"preview scale {scale}", key="preview_scale", expected=f"{lo} … {hi}")
        if scale != self.preview_scale:
            self.preview_scale = scale
            self.events.preview_scale.emit(scale)
            self._request_all()

    def set_split(self, on: bool) -> None:
        """Solve the first two projectors together where they overlap (on) or each alone."""
        if bool(on) != self.split:
            self.split = bool(on)
            self._link_pair()
            self.events.split.emit(self.split)
            self._request_all()

    def set_source(self, name: str, source: str) -> None:
        """Choose where projector ``name`` takes its pose from; "scene" restores the scene pose."""
        if source not in POSE_SOURCES:
            raise ColorstationError(f"unknown pose source {source!r}", expected=" | ".join(POSE_SOURCES))
        state = self.projectors[name]
        if source == "tracking" and state.tracked_body is None:
            raise ColorstationError(
                f"projector {name!r} has no tracking body", file=self.scene.source, key=f"projectors.{name}.tracking"
            )
        if source == state.source:
            return
        state.source = source
        if state.tracking_lost:
            state.tracking_lost = False
            self.events.tracking.emit(name)
        self.events.source.emit(name)
        if source == "scene":
            self.set_pose(name, state.scene_pose, "scene")

    def set_pose(self, name: str, pose: Pose, source: str, stamp: float | None = None) -> bool:
        """A new pose from ``source``; ignored (False) unless it is the projector's source."""
        state = self.projectors[name]
        if source != state.source:
            return False
        state.pose = pose
        state.pose_stamp = self.clock() if stamp is None else stamp
        self.events.pose.emit(name)
        self._request(name)
        return True

    def set_tracking_lost(self, name: str, lost: bool) -> None:
        """Mark a tracked projector lost (its image freezes) or tracked again."""
        state = self.projectors[name]
        if lost != state.tracking_lost:
            state.frozen = {"display": state.display_frame(), "overlay": state.overlay_frame()} if lost else {}
            state.tracking_lost = lost
            self.events.tracking.emit(name)
            if not lost:
                self._request(name)

    def job(self, name: str, kind: str) -> SolveJob | PairJob | None:
        """The job that brings ``kind`` of projector ``name`` up to date: its pair's
        :class:`PairJob` while it is split, else a :class:`SolveJob`; None while frozen
        and for "split" of a projector solved alone.

        A pair is solved while either projector is tracked, a frozen one at its last
        pose; only the other one's frame is accepted (see :meth:`accept_frame`). No
        "preview" either while a split solved at a moving scale follows the motion on
        screen (:meth:`ProjectorState.moving_split_follows`): the preview alone would
        not be shown, and the split thread gets its CPU.
        """
        pair = self._pair_for(name, kind)
        if pair is not None:
            states = [self.projectors[n] for n in pair]
            if all(s.tracking_lost for s in states):
                return None
            return PairJob(
                self.station,
                pair,
                kind,
                self.variant,
                self.options,
                {s.name: s.pose for s in states},
                self._scale(kind),
                {s.name: s.pose_stamp for s in states},
                self.clock(),
            )
        state = self.projectors[name]
        if state.tracking_lost or kind == "split":
            return None
        if kind == "preview" and state.moving_split_follows():
            return None  # the split solved while moving is on screen: its CPU, not a preview nobody sees
        return SolveJob(
            self.station,
            name,
            kind,
            self.variant,
            self.options,
            state.pose,
            self._scale(kind),
            state.pose_stamp,
            self.clock(),
        )

    def expects(self, job: SolveJob | PairJob) -> bool:
        """Whether a job fits the split setting: a pair job for :attr:`split_pair`, a single
        job for a projector (and kind) the split leaves alone (waiting ones that do not are dropped)."""
        if isinstance(job, PairJob):
            return job.names == self._pair_for(job.names[0], job.kind)
        return self._pair_for(job.projector, job.kind) is None

    def accept_frame(self, solved: SolvedFrame) -> bool:
        """Store a solved frame unless it is stale (other scene, variant, options or scale,
        solved alone or as a pair against the split setting, older poses than the frame
        kept, or the projector is frozen); announces ``frame``."""
        job = solved.job
        state = self.projectors.get(job.projector)
        if (
            state is None
            or state.tracking_lost
            or not self._matches_settings(job)
            or job.pair != self._pair_for(job.projector, job.kind)
        ):
            return False
        current = state.frames.get(job.kind)
        if current is not None and _older(job, current.job):
            return False
        now = self.clock()
        state.frames[job.kind] = solved
        state.rates[job.kind].tick(now)
        state.latency_ms[job.kind] = (now - job.pose_stamp) * 1e3
        self.events.frame.emit(job.projector, job.kind)
        return True

    def report_error(self, message: str) -> None:
        self.events.error.emit(message)

    def rate(self, name: str, kind: str) -> float:
        return self.projectors[name].rates[kind].rate(self.clock())

    def overlay_kind(self, name: str) -> str:
        """The kind of the live overlay on screen: "split" while a split follows the motion
        (or is current), else "preview"."""
        solved = self.projectors[name].overlay_frame()
        return "split" if solved is not None and solved.job.kind == "split" else "preview"

    def overlay_rate(self, name: str) -> float:
        """Frames per second of the overlay on screen (:meth:`overlay_kind`)."""
        return self.rate(name, self.overlay_kind(name))

    def _scale(self, kind: str) -> float:
        return 1.0 if kind == "full" else self.preview_scale

    def _matches_settings(self, job: SolveJob) -> bool:
        """Same station, variant, options and scale (a split solved while moving: reduced from this scale)."""
        return (
            job.station is self.station
            and job.variant == self.variant
            and job.options == self.options
            and (job.reduced_from if job.moving else job.scale) == self._scale(job.kind)
        )

    def _pair_for(self, name: str, kind: str) -> tuple[str, str] | None:
        """The pair that solves ``kind`` of projector ``name``, or None (solved alone)."""
        pair = self.split_pair
        return pair if kind in PAIR_KINDS and pair is not None and name in pair else None

    def _link_pair(self) -> None:
        for state in self.projectors.values():
            state.partner = None
        pair = self.split_pair
        if pair is not None:
            lead, follow = (self.projectors[n] for n in pair)
            lead.partner, follow.partner = follow, lead

    def _request(self, name: str) -> None:
        if not self.projectors[name].tracking_lost:
            self.events.request.emit(name)

    def _request_all(self) -> None:
        for name in self.projectors:
            self._request(name)


def _older(job: SolveJob, than: SolveJob) -> bool:
    """``job`` was solved at an older pose than ``than`` (for one pair: or an older partner pose,
    or the same poses at a reduced scale while ``than`` has the full one)."""
    if job.pose_stamp != than.pose_stamp:
        return job.pose_stamp < than.pose_stamp
    if job.pair is None or job.pair != than.pair:
        return False
    if job.partner_stamp != than.partner_stamp:
        return job.partner_stamp < than.partner_stamp
    return job.moving and not than.moving
