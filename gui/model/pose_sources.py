"""Where projector poses come from besides the scene: manual nudges, a recorded
trajectory, live DTrack2 tracking. Qt-free; :class:`PoseFeeds` pushes poses into a
:class:`gui.model.review.StationModel` when the application calls :meth:`PoseFeeds.tick`
(about 60 times a second).

Trajectories played here are **projector** poses in scene units, one JSON line
each (docs/formats.md), which is what ``colorstation track SCENE --listen …
--json`` prints; ``"t"`` (s) sets the timing, else lines play at ``rate`` Hz.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from colorstation.errors import TrackingError
from colorstation.poses import Pose
from colorstation.tracking.mapping import BodyMapping
from colorstation.tracking.receiver import LOST_AFTER_S, DTrackReceiver, parse_host_port
from colorstation.tracking.replay import TrajectorySample, read_trajectory

DEFAULT_RATE = 60.0  # Hz, for trajectory lines without "t"
# A tracked projector standing still streams poses that differ by the tracker's noise (DTrack:
# ~0.1 mm and ~0.01°, 0.35 mm on the object at 2 m). Each would be a new pose to solve, so the
# pair never rests and its full-resolution split never starts. A tracked pose is taken only
# once it moves the projected content by more than this from the pose the station holds: a
# dead band, not a filter, so a slow drift is followed in steps of at most this much.
STILL_SHIFT_M = 0.5e-3  # below the registration's 0.6 mm mean error (issue 11)
LEVER_M = 2.0  # throw at which a turn is turned into a shift on the object (the design's 1.6-2.2 m)


def rotation_xyz(angles_deg: Sequence[float]) -> np.ndarray:
    """R = R_y(pan) · R_x(tilt) · R_z(roll), angles in degrees about the device axes
    (x right, y down, z forward: pan turns left/right, tilt up/down, roll about the lens)."""
    tilt, pan, roll = np.radians([angles_deg[1], angles_deg[0], angles_deg[2]])
    cx, sx, cy, sy, cz, sz = np.cos(tilt), np.sin(tilt), np.cos(pan), np.sin(pan), np.cos(roll), np.sin(roll)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Ry @ Rx @ Rz


def manual_pose(base: Pose, translation: Sequence[float], angles_deg: Sequence[float]) -> Pose:
    """``base`` moved by ``translation`` (3,) along the world axes (scene units) and turned
    by (pan, tilt, roll) degrees about its own axes."""
    return Pose(base.rotation @ rotation_xyz(angles_deg), base.position + np.asarray(translation, float))


def content_shift_m(a: Pose, b: Pose, units_scale: float, lever_m: float = LEVER_M) -> float:
    """Upper bound, in metres, of how far content projected from pose ``a`` lands from where
    pose ``b`` puts it at distance ``lever_m``: |ΔC| + lever · θ, θ the angle of R_b R_aᵀ.
    ``units_scale``: metres per scene unit."""
    cos_theta = np.clip((np.trace(b.rotation @ a.rotation.T) - 1.0) / 2.0, -1.0, 1.0)
    moved = float(np.linalg.norm(b.position - a.position)) * units_scale
    return moved + lever_m * float(np.arccos(cos_theta))


@dataclass
class TrajectoryPlayer:
    """Plays trajectory samples against a clock; ``loop`` restarts at the end.

    ``position`` is the playback time in s from the first sample.
    """

    samples: list[TrajectorySample]
    rate: float = DEFAULT_RATE
    loop: bool = True
    playing: bool = False
    position: float = 0.0
    _started: float = 0.0  # clock time at which position 0 would have played

    def __post_init__(self):
        if not self.samples:
            raise TrackingError("trajectory has no poses", expected="one pose per line")
        if all(s.t is not None for s in self.samples):
            t = np.array([s.t for s in self.samples])
            if np.any(np.diff(t) < 0):
                raise TrackingError("trajectory times decrease", key="t", expected="non-decreasing t")
            self.times = t - t[0]
        else:
            self.times = np.arange(len(self.samples)) / self.rate
        self.duration = float(self.times[-1]) + 1.0 / self.rate

    @classmethod
    def from_file(cls, path, **kwargs) -> TrajectoryPlayer:
        return cls(read_trajectory(path), **kwargs)

    def play(self, now: float) -> None:
        if not self.playing:
            self.playing = True
            self._started = now - self.position

    def pause(self, now: float) -> None:
        if self.playing:
            self.advance(now)
            self.playing = False

    def seek(self, position: float, now: float) -> None:
        self.position = float(np.clip(position, 0.0, self.duration))
        self._started = now - self.position

    def advance(self, now: float) -> int:
        """Update ``position`` to ``now`` and return the index of the sample to show."""
        if self.playing:
            self.position = now - self._started
            if self.position >= self.duration:
                if self.loop:
                    self.position %= self.duration
                    self._started = now - self.position
                else:
                    self.position = self.duration
                    self.playing = False
        return self.index()

    def index(self) -> int:
        return int(np.searchsorted(self.times, self.position, side="right") - 1)


class TrackingSource:
    """A DTrack2 receiver in its own thread plus the scene's body → projector mapping."""

    def __init__(self, scene, address: str, lost_after: float = LOST_AFTER_S, tracker: str | None = None):
        self.mapping = BodyMapping.from_scene(scene)
        if not self.mapping.projectors:
            raise TrackingError("no projector has a [tracking] entry", file=scene.source, key="projectors.*.tracking")
        host, port = parse_host_port(address)
        self.receiver = DTrackReceiver(host, port, lost_after=lost_after, tracker=tracker)
        self.receiver.start()

    @property
    def address(self) -> tuple[str, int]:
        return self.receiver.address

    @property
    def lost_after(self) -> float:
        return self.receiver.lost_after

    @lost_after.setter
    def lost_after(self, seconds: float) -> None:
        self.receiver.lost_after = seconds

    def current(self, now: float | None = None):
        """:meth:`BodyMapping.current`: the newest ProjectorTrack (or None) per tracked projector."""
        return self.mapping.current(self.receiver, now)

    def close(self) -> None:
        self.receiver.close()


class PoseFeeds:
    """Trajectory players and the tracking source of a session, pushed into the model."""

    def __init__(self, model, clock: Callable[[], float] = time.monotonic, still_shift_m: float = STILL_SHIFT_M):
        self.model = model
        self.clock = clock
        self.still_shift_m = still_shift_m  # tracked poses closer than this to the held one are noise
        self.players: dict[str, TrajectoryPlayer] = {}
        self.manual_offsets: dict[str, tuple[tuple, tuple]] = {}  # (translation, angles) per projector
        self.tracking: TrackingSource | None = None
        self._shown: dict[str, object] = {}  # last sample index / tracking frame pushed per projector
        self._held: dict[str, Pose] = {}  # the last tracked pose pushed per projector
        model.events.station.connect(self._on_station)
        model.events.source.connect(self._on_source)

    def _on_station(self, _station) -> None:
        self.players.clear()
        self.manual_offsets.clear()
        self._shown.clear()
        self._held.clear()
        self.disconnect_tracking()

    def _on_source(self, name: str) -> None:
        self._shown.pop(name, None)
        self._held.pop(name, None)

    def manual(self, name: str, translation, angles_deg) -> None:
        """Projector ``name`` at its scene pose moved by ``translation`` and turned by
        (pan, tilt, roll) ``angles_deg`` (see :func:`manual_pose`); kept per projector."""
        self.manual_offsets[name] = (tuple(translation), tuple(angles_deg))
        state = self.model.projectors[name]
        self.model.set_pose(name, manual_pose(state.scene_pose, translation, angles_deg), "manual")

    def load_trajectory(self, name: str, path, rate: float = DEFAULT_RATE) -> TrajectoryPlayer:
        player = TrajectoryPlayer.from_file(path, rate=rate)
        self.players[name] = player
        self._shown.pop(name, None)
        return player

    def connect_tracking(
        self, address: str, lost_after: float = LOST_AFTER_S, tracker: str | None = None
    ) -> TrackingSource:
        """Listen on ``address`` (HOST:PORT); ``tracker``: take datagrams from that host only."""
        self.disconnect_tracking()
        self.tracking = TrackingSource(self.model.scene, address, lost_after, tracker)
        return self.tracking

    def disconnect_tracking(self) -> None:
        if self.tracking is not None:
            self.tracking.close()
            self.tracking = None

    def tick(self, now: float | None = None) -> None:
        """Push the poses due at ``now`` for projectors on trajectory or tracking."""
        now = self.clock() if now is None else now
        tracks = None
        for name, state in self.model.projectors.items():
            if state.source == "trajectory" and name in self.players:
                player = self.players[name]
                index = player.advance(now)
                if self._shown.get(name) != index:
                    self._shown[name] = index
                    due = now - (player.position - player.times[index])  # when the pose was due
                    self.model.set_pose(name, player.samples[index].pose, "trajectory", due)
            elif state.source == "tracking":
                if self.tracking is None:
                    self.model.set_tracking_lost(name, True)
                    continue
                tracks = self.tracking.current(now) if tracks is None else tracks
                track = tracks.get(name)
                if track is None or track.lost:
                    self.model.set_tracking_lost(name, True)
                    continue
                self.model.set_tracking_lost(name, False)
                key = ("track", track.frame, track.received)
                if self._shown.get(name) != key:
                    self._shown[name] = key
                    if not self._still(name, track.pose):
                        self._held[name] = track.pose
                        self.model.set_pose(name, track.pose, "tracking", track.received)

    def _still(self, name: str, pose: Pose) -> bool:
        """Whether a tracked ``pose`` is within the dead band of the last tracked pose pushed
        for ``name`` (the first one since tracking started is always taken)."""
        held = self._held.get(name)
        return held is not None and content_shift_m(held, pose, self.model.scene.units_scale) <= self.still_shift_m

    def close(self) -> None:
        self.disconnect_tracking()
