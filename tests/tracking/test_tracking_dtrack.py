"""DTrack2 ASCII parser: layout of §7.1, column-major matrix, junk never crashes."""

import numpy as np
import pytest

from colorstation.tracking.dtrack import parse_datagram

# The real sample of the instruments reference, §7.1.
REAL_6D = (
    b"6d 1 [0 1.000][-475.292 -567.632 -53.704 135.5743 5.7618 -3.3069]"
    b"[0.993291 0.111352 0.031199 0.057393 -0.708916 0.702954 0.100393 -0.696447 -0.710551]"
)


def _rot_y(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _block(R):
    return " ".join(f"{v:.9f}" for v in R.T.reshape(9))


def test_real_sample_golden():
    f = parse_datagram(b"fr 21\r\nts 44597.740000\r\n6dcal 1\r\n" + REAL_6D + b"\r\n")
    assert f.frame == 21 and f.ts == pytest.approx(44597.74)
    assert f.warnings == () and f.ignored == 1  # 6dcal
    body = f.bodies[0]
    assert body.quality == 1.0
    np.testing.assert_array_equal(body.position_mm, [-475.292, -567.632, -53.704])
    # column-major: b0=R00, b1=R10, b2=R20, b3=R01 ...
    np.testing.assert_allclose(body.rotation[:, 0], [0.993291, 0.111352, 0.031199], atol=2e-6)
    np.testing.assert_allclose(body.rotation[0, :], [0.993291, 0.057393, 0.100393], atol=2e-6)
    np.testing.assert_allclose(body.rotation.T @ body.rotation, np.eye(3), atol=1e-12)


def test_column_major_rotation_y():
    # SampleMath.h rotationY puts -sin at index 2, i.e. R[2][0] = -sin.
    R = _rot_y(30.0)
    f = parse_datagram(f"fr 1\n6d 1 [4 0.5][1 2 3][{_block(R)}]".encode())
    np.testing.assert_allclose(f.bodies[4].rotation, R, atol=1e-9)
    assert f.bodies[4].rotation[2, 0] == pytest.approx(-0.5)
    assert f.bodies[4].quality == 0.5


def test_several_bodies_untracked_and_surplus_values():
    R = _rot_y(-10.0)
    data = (
        f"fr 7\n6d 3 [0 0.9][10 20 30 0 0 0 99][{_block(R)} 5]"
        f" [2 -1.000][0 0 0 0 0 0][0 0 0 0 0 0 0 0 0]"
        f" [5 1.0][-1 -2 -3 0 0 0][{_block(np.eye(3))}]"
    ).encode()
    f = parse_datagram(data)
    assert sorted(f.bodies) == [0, 5] and f.untracked == (2,)
    np.testing.assert_array_equal(f.bodies[0].position_mm, [10, 20, 30])
    assert f.warnings == ()


def test_unknown_line_types_ignored_without_warning():
    data = (
        b"fr 3\n6dcal 2\n3d 1 [5 1.000][1.0 2.0 3.0]\n"
        b"6df2 1 1 [0 1.000 3 2][0 0 0][1 0 0 0 1 0 0 0 1][0 0 0][0.0 0.0]\n"
        b"gl 0\nglcal 0\n6dmt2 0\n" + REAL_6D
    )
    f = parse_datagram(data)
    assert f.ignored == 6 and f.warnings == () and list(f.bodies) == [0]


@pytest.mark.parametrize(
    "junk",
    [
        b"hello world",
        b"\xff\xfe\x00",
        b"fr twelve",
        b"fr -1",
        b"fr 4294967296",
        b"ts nan",
        b"ts",
        b"6d 2 [0 1.0][1 2 3][1 0 0 0 1 0 0 0 1]",
        b"6d x",
        b"6d 1 [0 1.0][1 2 3] oops [1 0 0 0 1 0 0 0 1]",
        b"6d 1 [0 1.0][1 2][1 0 0 0 1 0 0 0 1]",
        b"6d 1 [0 1.0][1 2 3][1 0 0 0 1 0 0 0]",
        b"6d 1 [0 1.0][a b c][1 0 0 0 1 0 0 0 1]",
        b"6d 1 [0.5 1.0][1 2 3][1 0 0 0 1 0 0 0 1]",
        b"6d 1 [0 1.0][1 2 inf][1 0 0 0 1 0 0 0 1]",
        b"\x00" * 40,
        b"[[[]]]",
    ],
)
def test_junk_line_skipped_with_warning(junk):
    R = _rot_y(45.0)
    good = f"6d 1 [1 1.0][5 6 7][{_block(R)}]".encode()
    for data in (b"fr 9\n" + junk + b"\n" + good, b"fr 9\n" + good + b"\n" + junk):
        f = parse_datagram(data)
        assert f.frame == 9
        assert len(f.warnings) == 1, f.warnings
        np.testing.assert_allclose(f.bodies[1].rotation, R, atol=1e-9)


def test_body_with_non_rotation_skipped_others_kept():
    data = (f"6d 2 [0 1.0][1 2 3][2 0 0 0 2 0 0 0 2] [1 1.0][4 5 6][{_block(np.eye(3))}]").encode()
    f = parse_datagram(data)
    assert list(f.bodies) == [1] and len(f.warnings) == 1 and "orthonormal" in f.warnings[0]
    mirror = np.diag([1.0, 1.0, -1.0])
    f = parse_datagram(f"6d 1 [0 1.0][1 2 3][{_block(mirror)}]".encode())
    assert f.bodies == {} and "reflection" in f.warnings[0]


def test_surplus_values_of_fr_and_ts_ignored():
    f = parse_datagram(b"fr 12 7\nts 3.25 0\n6d 0")
    assert (f.frame, f.ts, f.warnings) == (12, 3.25, ())


def test_repeats_keep_first():
    e = _block(np.eye(3))
    data = f"fr 1\nfr 2\nts 1.5\nts 2.5\n6d 1 [0 1.0][1 1 1][{e}]\n6d 1 [0 1.0][9 9 9][{e}]".encode()
    f = parse_datagram(data)
    assert (f.frame, f.ts) == (1, 1.5) and len(f.warnings) == 3
    np.testing.assert_array_equal(f.bodies[0].position_mm, [1, 1, 1])
    f = parse_datagram(f"6d 2 [0 1.0][1 1 1][{e}] [0 1.0][2 2 2][{e}]".encode())
    np.testing.assert_array_equal(f.bodies[0].position_mm, [1, 1, 1])
    assert len(f.warnings) == 1


def test_line_separators_and_empty():
    e = _block(np.eye(3))
    for sep in (b"\r\n", b"\n", b"\r", b"\n\n\r"):
        f = parse_datagram(sep.join([b"fr 5", f"6d 1 [0 1.0][1 2 3][{e}]".encode(), b""]))
        assert f.frame == 5 and 0 in f.bodies and f.warnings == ()
    empty = parse_datagram(b"")
    assert not empty.has_content and empty.warnings == ()
    assert parse_datagram(b"fr 0\n6d 0").has_content
    assert not parse_datagram(b"garbage only here").has_content


def test_random_bytes_never_raise():
    rng = np.random.default_rng(1)
    for _ in range(300):
        n = int(rng.integers(0, 200))
        alphabet = np.frombuffer(b"fr6dts []0123456789.-e\r\n\xff", dtype=np.uint8)
        parse_datagram(bytes(rng.choice(alphabet, n)))
        parse_datagram(rng.bytes(n))


def test_ts2_line_fills_the_timestamp_from_seconds_and_microseconds():
    frame = parse_datagram(b"fr 21\r\nts2 1734440000 250000 1800\r\n6dcal 0\r\n")
    assert frame.frame == 21 and frame.ts == pytest.approx(1734440000.25, abs=1e-6) and not frame.warnings
    for bad in (b"ts2 12\n", b"ts2 12 1000000 5\n", b"ts2 -1 5 5\n", b"ts2 1.5 2 3\n"):
        frame = parse_datagram(b"fr 1\n" + bad)
        assert frame.ts is None and any("ts2" in w for w in frame.warnings)
    frame = parse_datagram(b"fr 1\nts 10.5\nts2 11 0 0\n")
    assert frame.ts == 10.5 and any("second timestamp" in w for w in frame.warnings)
