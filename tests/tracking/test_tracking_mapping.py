"""Body → projector mapping: eq. 2 against eq. 1, mm → scene units, tracking lost."""

from types import SimpleNamespace

import numpy as np
import pytest

from colorstation.errors import TrackingError
from colorstation.poses import Pose, look_at, projector_from_target, target_to_projector
from colorstation.tracking.dtrack import Body6D, parse_datagram
from colorstation.tracking.mapping import BodyMapping
from colorstation.tracking.receiver import DTrackReceiver
from colorstation.tracking.replay import encode_datagram


def _scene(units_scale, offsets):
    """Stand-in with the attributes of colorstation.scene.Scene the mapping reads."""
    projectors = {
        name: SimpleNamespace(
            tracking=None if spec is None else SimpleNamespace(body=spec[0], target_to_projector=spec[1])
        )
        for name, spec in offsets.items()
    }
    return SimpleNamespace(projectors=projectors, units_scale=units_scale)


def _rig():
    """A projector and its target at calibration time (metres), and eq. 1's offset."""
    projector = look_at([0.3, -1.8, 0.6], [0.0, 0.0, 0.3])
    target = look_at([0.25, -1.7, 0.75], [1.0, 0.5, 2.0])
    return projector, target, target_to_projector(projector, target)


def _body(pose_m, body_id=2, quality=0.9):
    return Body6D(body_id, quality, pose_m.position * 1000.0, pose_m.rotation)


def test_projector_at_calibration_pose_is_recovered():
    projector, target, offset = _rig()
    mapping = BodyMapping.from_scene(_scene(1.0, {"left": (2, offset), "fixed": None}))
    assert mapping.projectors == ("left",)
    got = mapping.projector_pose("left", _body(target))
    np.testing.assert_allclose(got.rotation, projector.rotation, atol=1e-12)
    np.testing.assert_allclose(got.position, projector.position, atol=1e-12)


@pytest.mark.parametrize("units_scale", [1.0, 0.001])
def test_moved_target_moves_projector_rigidly(units_scale):
    projector, target, offset_m = _rig()
    to_units = 1.0 / units_scale
    offset = Pose(offset_m.rotation, offset_m.position * to_units)
    mapping = BodyMapping.from_scene(_scene(units_scale, {"left": (2, offset)}))
    moved = look_at([1.0, -1.0, 1.2], [0.2, 0.3, 0.1])  # the target somewhere else, metres
    got = mapping.projector_pose("left", _body(moved))
    expected = projector_from_target(moved, offset_m)
    np.testing.assert_allclose(got.rotation, expected.rotation, atol=1e-12)
    np.testing.assert_allclose(got.position, expected.position * to_units, rtol=1e-12, atol=1e-9)
    # rigid: the projector keeps its distance from the target
    assert np.linalg.norm(got.position - moved.position * to_units) == pytest.approx(
        np.linalg.norm(offset.position), rel=1e-12
    )


def test_map_frame_only_tracked_bodies_in_scene_order():
    _, target, offset = _rig()
    mapping = BodyMapping.from_scene(_scene(1.0, {"b": (1, offset), "a": (2, offset), "c": (2, offset)}))
    data = encode_datagram(40, 3.5, {2: target, 7: target}, untracked=[1])
    tracks = mapping.map_frame(parse_datagram(data))
    assert [(t.projector, t.body, t.frame, t.ts) for t in tracks] == [("a", 2, 40, 3.5), ("c", 2, 40, 3.5)]
    assert tracks[0].quality == 1.0 and not tracks[0].lost


def test_current_from_receiver_marks_lost():
    _, target, offset = _rig()
    mapping = BodyMapping.from_scene(_scene(1.0, {"left": (2, offset), "right": (3, offset)}))
    now = [50.0]
    with DTrackReceiver("127.0.0.1", 0, lost_after=0.2, clock=lambda: now[0]) as receiver:
        receiver._take(parse_datagram(encode_datagram(1, None, {2: target})), now[0])
        state = mapping.current(receiver)
        assert state["right"] is None
        assert state["left"].frame == 1 and state["left"].received == 50.0 and not state["left"].lost
        now[0] += 0.3
        frozen = mapping.current(receiver)["left"]
        assert frozen.lost
        np.testing.assert_array_equal(frozen.pose.position, state["left"].pose.position)


def test_bad_units_scale():
    with pytest.raises(TrackingError, match="units_scale"):
        BodyMapping({}, 0.0)
