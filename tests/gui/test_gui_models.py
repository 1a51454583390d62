"""Qt-free parts of the GUI: model events, rates, pose sources, display images, 3D maths.

``FakeStation`` (also used by the other GUI tests) has the engine Station's
``scene``/``geometry``/``solve`` interface on an 80 × 60 plane: pixels left of
``x = pose.x − 0.15`` are out of gamut, so moving a projector moves the mask.
``fake_split`` stands in for ``colorstation.split.overlap.solve_overlapping`` on it.
"""

from __future__ import annotations

import ast
import socket
import threading
import time
from dataclasses import fields, replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from colorstation.errors import ColorstationError, SolveCancelled, TrackingError
from colorstation.lut.model.sparse import FitReport
from colorstation.poses import Pose, look_at
from colorstation.solve.frame import MASK_FALLBACK, MASK_IN_GAMUT, MASK_OFF, MASK_OVERLAP, ProjectorFrame, SolveOptions
from colorstation.solve.pixels import PixelGeometry
from colorstation.split.images import SplitFrame
from colorstation.tracking.replay import TrajectorySample, encode_datagram, write_trajectory
from gui.model import imaging
from gui.model.events import Event, RateMeter
from gui.model.jobs import solve_job
from gui.model.pose_sources import PoseFeeds, TrajectoryPlayer, content_shift_m, manual_pose, rotation_xyz
from gui.model.review import DisplaySettings, StationModel
from gui.model.surface import MAX_RADIUS, OrbitCamera, frustum, sample_surface, splat, splat_radius

W, H = 80, 60
XYZ_D50 = np.array([96.42, 100.0, 82.49])
VARIANTS = {"sand": (64.0, 9.0, 26.0), "red": (40.0, 55.0, 35.0)}
GUI = Path(__file__).resolve().parents[2] / "gui"
OVERLAP_X = 0.05  # the fake pair's images overlap on the strip |x| < 0.05 of the plane


def fake_scene(tracked: bool = True):
    intr = SimpleNamespace(width=W, height=H, fx=100.0, fy=100.0, cx=39.5, cy=29.5)
    xs = np.linspace(-0.5, 0.5, 11)
    X, Y = np.meshgrid(xs, xs * 0.75, indexing="ij")
    vertices = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    a = (np.arange(10)[:, None] * 11 + np.arange(10)[None, :]).ravel()
    faces = np.concatenate([np.stack([a, a + 11, a + 12], 1), np.stack([a, a + 12, a + 1], 1)])
    tracking = SimpleNamespace(body=1, target_to_projector=Pose(np.eye(3), np.zeros(3))) if tracked else None
    projectors = {
        name: SimpleNamespace(
            name=name,
            intrinsics=intr,
            pose=look_at((x, -0.2, 1.5), (x, 0, 0)),
            tracking=tracking if name == "left" else None,
            lut=SimpleNamespace(measurement_pixel=(40, 30)),
        )
        for name, x in (("left", -0.1), ("right", 0.1))
    }
    return SimpleNamespace(
        name="Fake panel",
        source=Path("fake/scene.toml"),
        units_scale=1.0,
        projectors=projectors,
        variants={v: {} for v in VARIANTS},
        mesh=SimpleNamespace(vertices=vertices, faces=faces),
        material_names=("clay",),
        ambient=SimpleNamespace(up=np.array([0.0, 0.0, 1.0]), irradiance=np.zeros(81)),
        white=SimpleNamespace(XYZ_n=XYZ_D50),
    )


AUTO_OFFSET = 3.0
"""The A_g a FakeStation resolves "auto" to."""


class FakeStation:
    """Engine Station look-alike; ``delay`` s per solve; records what it solved."""

    def __init__(self, path=None, delay: float = 0.0, tracked: bool = True):
        self.scene = fake_scene(tracked)
        self.delay = delay
        self.refined: list[bool] = []  # refine_stray of each solve (a preview keeps the last stray field)
        self.solved: list[tuple[str, str, float]] = []  # (projector, variant, scale)
        self.pairs: list[tuple[tuple[str, str], str, float]] = []  # split by fake_split: (names, variant, scale)
        self._lock = threading.Lock()

    def luts(self, name):
        """Per-projector LUTs: only the fit report the projector table shows (a 5³ LUT for "right")."""
        if name == "left":
            return SimpleNamespace(lut_fit=FitReport(False, (12, 12, 12), 1728))
        report = FitReport(True, (5, 5, 5), 125, (17, 17, 17), 0.0, 0.0, 0.3, 0.9, 0.05, 0.1, 0.2, 111)
        return SimpleNamespace(lut_fit=report)

    def geometry(self, name, pose=None, scale=1.0):
        pose = pose or self.scene.projectors[name].pose
        w, h = max(1, round(W * scale)), max(1, round(H * scale))
        v, u = np.indices((h, w))
        on = (u >= 0.1 * w) & (u < 0.9 * w) & (v >= 0.1 * h) & (v < 0.9 * h)
        index = np.flatnonzero(on)
        point = np.column_stack(
            [
                (u.ravel()[index] + 0.5) / w - 0.5 + pose.position[0],
                ((v.ravel()[index] + 0.5) / h - 0.5) * 0.75,
                np.zeros(len(index)),
            ]
        )
        distance = np.linalg.norm(point - pose.position, axis=1)
        normal = np.tile([0.0, 0.0, 1.0], (len(index), 1))
        return PixelGeometry(
            w,
            h,
            index,
            np.zeros(len(index), np.int64),
            distance,
            np.ones(len(index)),
            normal,
            point,
            np.zeros(0, np.int64),
            0.1,
        )

    def solve(self, name, variant, options=SolveOptions(), pose=None, scale=1.0, geometry=None, refine_stray=True):
        self.refined.append(refine_stray)
        time.sleep(self.delay)
        geometry = geometry or self.geometry(name, pose, scale)
        n = geometry.width * geometry.height
        rgb = np.full((n, 3), np.nan, np.float32)
        mask = np.zeros(n, np.uint8)
        de = np.full(n, np.nan, np.float32)
        desired = np.full((n, 3), np.nan, np.float32)
        pose_x = geometry.point[:, 0].mean() if len(geometry.index) else 0.0
        bad = geometry.point[:, 0] < pose_x - 0.15
        offset = AUTO_OFFSET if options.lightness_offset == "auto" else options.lightness_offset
        lab = np.array(VARIANTS[variant]) + [offset, 0, 0]
        idx = geometry.index
        desired[idx] = lab
        achieved = desired.copy()
        achieved[idx[bad]] = lab - [20, 0, 0]
        rgb[idx] = 0.5
        rgb[idx[bad]] = 0.0 if options.out_of_gamut == "black" else 1.0
        mask[idx] = np.where(bad, MASK_FALLBACK, MASK_IN_GAMUT)
        de[idx] = np.where(bad, 20.0, 0.0)
        with self._lock:
            self.solved.append((name, variant, geometry.width / W))
        h, w = geometry.height, geometry.width
        return ProjectorFrame(
            name,
            rgb.reshape(h, w, 3),
            mask.reshape(h, w),
            de.reshape(h, w),
            desired.reshape(h, w, 3),
            achieved.reshape(h, w, 3),
            {"solve_total": 1.0},
            lightness_offset=offset,
        )


def fake_split(
    station,
    names,
    variant,
    options=SolveOptions(),
    poses=None,
    *,
    scale=1.0,
    geometries=None,
    cancelled=None,
    compare=True,
):
    """``solve_overlapping`` look-alike on a FakeStation: each projector solved alone, then its
    in-gamut pixels on the strip |x| < OVERLAP_X become class 3; ``station.pairs`` records it
    (the greedy count only with ``compare``, as the real split)."""
    poses, geometries = poses or {}, geometries or {}
    frames = {}
    for i, name in enumerate(names):
        if cancelled is not None and cancelled():
            raise SolveCancelled("cancelled")
        geometry = geometries.get(name) or station.geometry(name, poses.get(name), scale)
        frame = station.solve(name, variant, options, geometry=geometry)
        mask = frame.mask.reshape(-1)
        rows = np.flatnonzero((np.abs(geometry.point[:, 0]) < OVERLAP_X) & (mask[geometry.index] == MASK_IN_GAMUT))
        mask[geometry.index[rows]] = MASK_OVERLAP
        m = int(rows.size)
        overlap = dict(
            partner=names[1 - i],
            role=("lead", "follow")[i],
            method="search",
            pixels=m,
            solved=m,
            greedy_solved=m // 2 if compare else None,
            search_solved=m,
            alone=0,
            gained=m,
            solved_fraction=1.0 if m else None,
            gained_fraction=1.0 if m else None,
        )
        frames[name] = SplitFrame(**{f.name: getattr(frame, f.name) for f in fields(ProjectorFrame)}, overlap=overlap)
    with station._lock:
        station.pairs.append((tuple(names), variant, scale))
    return frames


class Recorder:
    """Collects the arguments of every event of a model's event group."""

    def __init__(self, events, *names):
        self.calls = []
        for name in names:
            getattr(events, name).connect(lambda *args, n=name: self.calls.append((n, *args)))

    def names(self):
        return [c[0] for c in self.calls]


# -- model ---------------------------------------------------------------------------
def test_gui_models_import_no_qt():
    modules = sorted((GUI / "model").glob("*.py"))
    assert len(modules) >= 8
    for module in modules:
        tree = ast.parse(module.read_text())
        roots = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        roots |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        assert not roots & {"PyQt6", "pyqtgraph"}, module.name


def test_event_connect_emit_disconnect():
    seen = []
    event = Event("x")
    event.connect(seen.append)
    event.connect(seen.append)  # connected once
    event.emit(3)
    event.disconnect(seen.append)
    event.emit(4)
    assert seen == [3]


def test_rate_meter_counts_and_decays():
    meter = RateMeter(window_s=1.0)
    for i in range(21):
        meter.tick(10 + i * 0.05)
    assert meter.rate(11.0) == pytest.approx(20.0)
    assert meter.rate(12.5) == 0.0


def test_station_model_announces_each_change_and_requests_solves():
    model = StationModel(clock=lambda: 5.0)
    rec = Recorder(model.events, "station", "variant", "options", "request", "pose", "source")
    model.set_station(FakeStation())
    assert model.variant == "sand" and set(model.projectors) == {"left", "right"}
    assert rec.names() == ["station", "request", "request"]
    rec.calls.clear()
    model.set_variant("red")
    model.set_variant("red")  # unchanged: silent
    model.set_options(out_of_gamut="clip", lightness_offset=-5.0)
    assert rec.names() == ["variant", "request", "request", "options", "request", "request"]
    with pytest.raises(ColorstationError):
        model.set_variant("chrome")
    with pytest.raises(ColorstationError):
        model.set_options(out_of_gamut="magic")
    assert model.options.out_of_gamut == "clip"


def test_pose_from_inactive_source_is_ignored():
    model = StationModel()
    model.set_station(FakeStation())
    pose = look_at((0.3, -0.2, 1.5), (0.3, 0, 0))
    assert not model.set_pose("left", pose, "trajectory")
    model.set_source("left", "trajectory")
    assert model.set_pose("left", pose, "trajectory", stamp=1.0)
    assert model.projectors["left"].pose is pose and model.projectors["left"].pose_stamp == 1.0
    model.set_source("left", "scene")
    assert model.projectors["left"].pose is model.projectors["left"].scene_pose
    with pytest.raises(ColorstationError):
        model.set_source("right", "tracking")  # right has no tracking body


def test_tracking_lost_freezes_jobs_and_frames():
    model = StationModel()
    model.set_station(FakeStation())
    model.set_source("left", "tracking")
    job = model.job("left", "preview")
    rec = Recorder(model.events, "tracking", "request")
    model.set_tracking_lost("left", True)
    assert model.job("left", "preview") is None
    station = model.station
    solved = _solved(station, job)
    assert not model.accept_frame(solved)  # frozen: nothing new is shown
    model.set_tracking_lost("left", False)
    assert rec.names() == ["tracking", "tracking", "request"]
    assert model.accept_frame(solved)


def _solved(station, job):
    return solve_job(job, {})


def test_a_preview_keeps_the_last_stray_field_and_the_full_image_refines_it():
    model = StationModel()
    model.set_station(FakeStation())
    preview = model.job("left", "preview")
    for job in (preview, replace(preview, kind="full", scale=1.0)):
        _solved(model.station, job)
    assert model.station.refined == [False, True]


def test_accept_frame_drops_stale_results():
    model = StationModel()
    model.set_station(FakeStation())
    old = _solved(model.station, model.job("left", "preview"))
    model.set_variant("red")
    assert not model.accept_frame(old)  # solved for the previous variant
    new = _solved(model.station, model.job("left", "preview"))
    assert model.accept_frame(new)
    model.set_source("left", "manual")
    model.set_pose("left", look_at((0.2, -0.2, 1.5), (0.2, 0, 0)), "manual", stamp=new.job.pose_stamp - 1)
    older_pose = _solved(model.station, model.job("left", "preview"))
    assert not model.accept_frame(older_pose)  # a pose older than the one shown
    model.set_preview_scale(0.5)
    assert not model.accept_frame(new)  # other preview scale
    assert model.projectors["left"].latency_ms["preview"] >= 0


def test_display_frame_prefers_full_resolution_of_same_pose():
    model = StationModel()
    model.set_station(FakeStation())
    model.set_split(False)  # each projector alone
    preview = _solved(model.station, model.job("left", "preview"))
    full = _solved(model.station, model.job("left", "full"))
    model.accept_frame(preview)
    assert model.projectors["left"].display_frame() is preview
    model.accept_frame(full)
    assert model.projectors["left"].display_frame() is full
    model.set_source("left", "manual")
    model.set_pose("left", look_at((0.2, -0.2, 1.5), (0.2, 0, 0)), "manual")
    moved = _solved(model.station, model.job("left", "preview"))
    model.accept_frame(moved)
    assert model.projectors["left"].display_frame() is moved  # the preview of the newer pose wins


def test_display_settings_validate_and_announce():
    d = DisplaySettings()
    rec = Recorder(d.events, "mode", "overlay", "de_max")
    d.set_mode("heatmap")
    d.set_overlay(False)
    d.set_de_max(5)
    assert rec.calls == [("mode", "heatmap"), ("overlay", False), ("de_max", 5.0)]
    with pytest.raises(ColorstationError):
        d.set_mode("xray")
    with pytest.raises(ColorstationError):
        d.set_de_max(0)


# -- pose sources --------------------------------------------------------------------
def test_manual_pose_turns_about_device_axes():
    base = look_at((0, -1, 0), (0, 0, 0))
    assert np.allclose(rotation_xyz([0, 0, 0]), np.eye(3))
    panned = manual_pose(base, [0.1, 0, 0], [90, 0, 0])
    assert np.allclose(panned.position, [0.1, -1, 0])
    assert np.allclose(panned.rotation[:, 2], base.rotation[:, 0], atol=1e-12)  # z turned onto old x
    tilted = manual_pose(base, [0, 0, 0], [0, 10, 0])
    assert np.allclose(tilted.rotation[:, 0], base.rotation[:, 0])  # tilt keeps the x axis
    assert np.allclose(tilted.rotation.T @ tilted.rotation, np.eye(3))


def test_trajectory_player_timing_pause_seek_loop():
    samples = [TrajectorySample(look_at((x, -1, 0), (x, 0, 0))) for x in np.linspace(0, 1, 6)]
    player = TrajectoryPlayer(samples, rate=10.0)
    assert player.duration == pytest.approx(0.6)
    player.play(100.0)
    assert player.advance(100.25) == 2
    player.pause(100.25)
    assert player.advance(105.0) == 2
    player.seek(0.45, 105.0)
    assert player.index() == 4
    player.play(105.0)
    assert player.advance(105.2) == 0  # looped: 0.65 → 0.05
    player.loop = False
    assert player.advance(106.0) == 5 and not player.playing
    timed = TrajectoryPlayer([TrajectorySample(s.pose, t) for s, t in zip(samples, [2, 2.5, 3, 4, 5, 6])])
    assert list(timed.times) == [0, 0.5, 1, 2, 3, 4]
    with pytest.raises(TrackingError):
        TrajectoryPlayer([TrajectorySample(s.pose, t) for s, t in zip(samples[:2], [1.0, 0.5])])
    with pytest.raises(TrackingError):
        TrajectoryPlayer([])


def test_feeds_play_a_trajectory_file_into_the_model(tmp_path):
    model = StationModel()
    model.set_station(FakeStation())
    poses = [look_at((x, -0.2, 1.5), (x, 0, 0)) for x in (0.0, 0.1, 0.2)]
    path = tmp_path / "traj.jsonl"
    write_trajectory(path, [TrajectorySample(p) for p in poses])
    feeds = PoseFeeds(model, clock=lambda: 50.0)
    player = feeds.load_trajectory("left", path, rate=10.0)
    seen = Recorder(model.events, "pose")
    feeds.tick(50.0)
    assert seen.calls == []  # the projector is still on its scene pose
    model.set_source("left", "trajectory")
    player.play(50.0)
    feeds.tick(50.0)
    feeds.tick(50.01)  # same sample: not pushed again
    feeds.tick(50.15)
    assert seen.calls == [("pose", "left"), ("pose", "left")]
    assert model.projectors["left"].pose is player.samples[1].pose
    assert model.projectors["left"].pose_stamp == pytest.approx(50.1)  # when it was due


def _send(port: int, frame: int, position_m, rotation=None) -> None:
    rotation = np.eye(3) if rotation is None else rotation
    data = encode_datagram(frame, None, {1: Pose(rotation, np.asarray(position_m, float))})
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(data, ("127.0.0.1", port))


def _wait_until(condition, timeout=3.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.01)
    return False


def test_feeds_follow_live_tracking_and_mark_it_lost():
    model = StationModel()
    model.set_station(FakeStation())
    feeds = PoseFeeds(model)
    tracking = feeds.connect_tracking("127.0.0.1:0", lost_after=0.3)
    try:
        model.set_source("left", "tracking")
        feeds.tick()
        assert model.projectors["left"].tracking_lost  # nothing received yet
        port = tracking.address[1]
        _send(port, 10, [0.25, -0.2, 1.5])
        assert _wait_until(lambda: tracking.receiver.latest(1) is not None)
        feeds.tick()
        state = model.projectors["left"]
        assert not state.tracking_lost
        assert np.allclose(state.pose.position, [0.25, -0.2, 1.5])  # mm → m, identity offset (eq. 2)
        _send(port, 9, [0.9, 0.0, 0.0])  # older frame: dropped by the receiver
        time.sleep(0.05)
        feeds.tick()
        assert np.allclose(state.pose.position, [0.25, -0.2, 1.5])
        assert _wait_until(lambda: (feeds.tick(), state.tracking_lost)[1], timeout=2.0)
        assert model.job("left", "preview") is None  # frozen
        pair = model.job("left", "full")  # the pair is still solved for the partner, at the frozen pose
        assert pair.names == ("left", "right") and pair.poses["left"] is state.pose
    finally:
        feeds.close()
    assert feeds.tracking is None


def test_content_shift_bounds_a_move_and_a_turn_on_the_object():
    a = Pose(np.eye(3), np.array([0.0, 0.0, 1.0]))
    assert content_shift_m(a, Pose(np.eye(3), np.array([0.0, 0.3, 1.4])), units_scale=1e-3) == pytest.approx(5e-4)
    turned = Pose(rotation_xyz((0.01, 0.0, 0.0)), a.position)  # 0.01° of pan
    assert content_shift_m(a, turned, units_scale=1.0) == pytest.approx(2.0 * np.radians(0.01), rel=1e-6)


def test_a_still_tracked_projector_does_not_stream_its_noise():
    """Tracker noise (0.1 mm, 0.005°) is not a new pose, so a still pair rests and its full split
    starts; a real move, or a drift past the dead band, is taken at once."""
    model = StationModel()
    model.set_station(FakeStation())
    feeds = PoseFeeds(model)
    tracking = feeds.connect_tracking("127.0.0.1:0")
    seen = []
    model.events.pose.connect(seen.append)
    try:
        model.set_source("left", "tracking")
        port, state = tracking.address[1], model.projectors["left"]
        steps = [
            (10, [0.25, -0.2, 1.5], None, True),  # the first tracked pose is taken
            (11, [0.2501, -0.2, 1.5], None, False),  # 0.1 mm of noise
            (12, [0.25, -0.1999, 1.5001], rotation_xyz((0.005, 0.0, 0.0)), False),  # 0.14 + 0.17 mm
            (13, [0.252, -0.2, 1.5], None, True),  # 2 mm: a move
        ]
        for frame, position, rotation, taken in steps:
            before = len(seen)
            _send(port, frame, position, rotation)
            assert _wait_until(lambda frame=frame: getattr(tracking.receiver.latest(1), "frame", None) == frame)
            feeds.tick()
            assert len(seen) - before == int(taken), frame
            if taken:
                assert np.allclose(state.pose.position, position)
    finally:
        feeds.close()


# -- imaging -------------------------------------------------------------------------
def _frame(scale=1.0, variant="sand", x=-0.1):
    st = FakeStation()
    return st.solve("left", variant, pose=look_at((x, -0.2, 1.5), (x, 0, 0)), scale=scale)


def test_Lab_to_sRGB_golden_values_and_table_path():
    lab = np.array([[100.0, 0, 0], [0.0, 0, 0], [50.0, 0, 0], [53.24, 80.09, 67.20]])
    d65 = np.array([95.047, 100.0, 108.883])
    srgb = imaging.Lab_to_sRGB(lab, d65)
    assert np.allclose(srgb[0], 1, atol=2e-3) and np.allclose(srgb[1], 0, atol=1e-6)
    assert np.allclose(srgb[2], 0.4663, atol=2e-3)  # L* 50 is sRGB 119
    assert np.allclose(srgb[3], [1, 0, 0], atol=5e-3)  # sRGB red
    assert np.allclose(imaging.Lab_to_sRGB([[100.0, 0, 0]], XYZ_D50), 1, atol=2e-3)  # white stays white
    lab = np.random.default_rng(1).uniform([0, -60, -60], [100, 60, 60], (500, 3))
    eight = imaging.Lab_to_sRGB8(lab, XYZ_D50).astype(int)
    assert np.abs(eight - np.round(imaging.Lab_to_sRGB(lab, XYZ_D50) * 255)).max() <= 1
    assert imaging.Lab_to_sRGB8(np.full((2, 3), np.nan), XYZ_D50).shape == (2, 3)


def test_compose_marks_out_of_gamut_with_hatch_and_outline():
    frame = _frame()
    image = imaging.compose(frame, "appearance", XYZ_D50, 1.0)
    bad = frame.mask == MASK_FALLBACK
    good = frame.mask == MASK_IN_GAMUT
    assert bad.any() and good.any()
    is_magenta = np.all(image == imaging.FALLBACK_COLOUR, axis=-1)
    assert is_magenta[imaging.region_edge(bad)].all()  # outline
    assert not is_magenta[good].any()
    assert len(np.unique(image[bad & ~imaging.region_edge(bad)].reshape(-1, 3), axis=0)) >= 2  # stripes
    assert np.all(image[frame.mask == MASK_OFF] == imaging.BACKGROUND)
    plain = imaging.compose(frame, "appearance", XYZ_D50, 1.0, overlay=False)
    assert np.all(plain[bad] == plain[bad][0])


def test_heat_map_and_drive_images():
    frame = _frame()
    heat = imaging.compose(frame, "heatmap", XYZ_D50, 0.5, de_max=10.0)  # 1-pixel outline
    bad = frame.mask == MASK_FALLBACK
    inner = bad & ~imaging.region_edge(bad)
    assert np.all(heat[inner] == imaging.HEAT_LUT[255])  # ΔE 20 saturates a 10 scale
    assert np.all(heat[frame.mask == MASK_IN_GAMUT] == imaging.HEAT_LUT[0])
    drive = imaging.drive_image(frame)
    assert np.all(drive[frame.mask == MASK_OFF] == 0)
    assert np.all(drive[frame.mask == MASK_IN_GAMUT] == 128)
    with pytest.raises(ValueError):
        imaging.base_image(frame, "xray", XYZ_D50)


def test_pixel_readout_and_surface_colours():
    frame = _frame()
    v = imaging.pixel_readout(frame, 40, 30)
    assert v["mask"] == MASK_IN_GAMUT and np.allclose(v["desired_Lab"], VARIANTS["sand"])
    assert imaging.pixel_readout(frame, W, 0) is None
    index = np.flatnonzero(frame.mask.reshape(-1) == MASK_FALLBACK)
    colours = imaging.surface_colours(frame, index, "appearance", XYZ_D50)
    assert np.all(colours == imaging.FALLBACK_COLOUR)


def test_the_indirect_share_overlay_shows_indirect_Y_over_the_pixels_total():
    frame = _frame()
    on = frame.mask != MASK_OFF
    off_colour = imaging.indirect_image(frame, XYZ_D50)[on][0]
    assert np.all(off_colour == imaging.HEAT_LUT[0])  # interreflection off: no indirect light
    L = frame.achieved_Lab[..., 0]
    Y = XYZ_D50[1] * ((L + 16) / 116) ** 3  # L* > 8 on the object here
    share = np.where(np.indices(L.shape)[1] < W // 2, 0.1, 0.4)  # left half 10 %, right half 40 %
    frame.indirect_Y = (share * Y).astype(np.float32)
    index = np.flatnonzero(on.reshape(-1))
    np.testing.assert_allclose(imaging.indirect_share(frame, XYZ_D50, index), share.reshape(-1)[index], rtol=1e-4)
    image = imaging.compose(frame, "indirect", XYZ_D50, 1.0, overlay=False)
    for rows, value in ((share == 0.1) & on, 0.1), ((share == 0.4) & on, 0.4):
        want = imaging.HEAT_LUT[int(value * 255 / imaging.INDIRECT_SHARE_MAX)]
        assert np.all(np.abs(image[rows].astype(int) - want) <= 3)
    assert np.all(image[~on] == imaging.BACKGROUND)
    colours = imaging.surface_colours(frame, index, "indirect", XYZ_D50)
    assert np.array_equal(colours, image.reshape(-1, 3)[index])
    assert imaging.pixel_readout(frame, 70, 30)["indirect_Y"] == pytest.approx(0.4 * Y[30, 70], rel=1e-5)


# -- 3D maths ------------------------------------------------------------------------
def test_surface_samples_cover_the_mesh_by_area():
    st = FakeStation()
    v, f = st.scene.mesh.vertices, st.scene.mesh.faces
    points, normals, spacing = sample_surface(v, f, n=4000)
    assert np.allclose(points[:, 2], 0) and np.allclose(np.abs(normals[:, 2]), 1)
    assert np.all(points.min(0)[:2] >= v.min(0)[:2]) and np.all(points.max(0)[:2] <= v.max(0)[:2])
    assert spacing == pytest.approx(np.sqrt(0.75 / 4000))
    left = np.mean(points[:, 0] < 0)
    assert left == pytest.approx(0.5, abs=0.05)  # uniform by area
    again = sample_surface(v, f, n=4000)
    assert np.array_equal(points, again[0])  # deterministic
    assert splat_radius(spacing, 1.0, 1000.0) == MAX_RADIUS and splat_radius(1e-6, 1.0, 1000.0) == 1


def test_orbit_camera_projects_target_to_centre_and_frustum():
    cam = OrbitCamera(np.zeros(3), np.array([0, 0, 1.0]), azimuth=30, elevation=20, distance=3)
    xy, depth = cam.project(np.array([[0, 0, 0], [0, 0, 1.0]]), 400, 300)
    assert np.allclose(xy[0], [200, 150]) and depth[0] == pytest.approx(3)
    assert xy[1, 1] < 150  # up is up on screen
    st = FakeStation()
    spec = st.scene.projectors["left"]
    corners = frustum(spec.intrinsics, spec.pose, 2.0)
    assert np.allclose(corners[0], spec.pose.position)
    local = spec.pose.world_to_device(corners[1:])
    assert np.allclose(local[:, 2], 2.0) and np.allclose(np.abs(local[:, 0]), 2.0 * 40 / 100)


def test_splat_nearest_wins_across_calls():
    image = np.zeros((5, 5, 4), np.uint8)
    zbuffer = np.full(25, np.inf)
    xy = np.array([[2.0, 2.0], [2.0, 2.0], [np.nan, 1.0]])
    colours = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8)
    splat(image, zbuffer, xy, np.array([2.0, 1.0, 1.0]), colours, 2)
    assert tuple(image[2, 2]) == (0, 255, 0, 255) and tuple(image[1, 1]) == (0, 255, 0, 255)
    assert image[0, 0, 3] == 0 and zbuffer[2 * 5 + 2] == 1.0
    splat(image, zbuffer, np.array([[2.0, 2.0]]), np.array([1.5]), colours[2:], 1)  # behind: hidden
    assert tuple(image[2, 2]) == (0, 255, 0, 255)
    splat(image, zbuffer, np.array([[2.0, 2.0]]), np.array([0.5]), colours[2:], 1)  # in front
    assert tuple(image[2, 2]) == (0, 0, 255, 255) and tuple(image[1, 1]) == (0, 255, 0, 255)
