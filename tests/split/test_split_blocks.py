"""The split's cancellation blocks change no result: the correspondence, the solo solve and the black level,
cut into small blocks with a check before each, equal the uncut passes (the demo pair at scale 0.1)."""

from pathlib import Path

import numpy as np
import pytest

import colorstation.solve.frame as frame_module
import colorstation.split.correspondence as correspondence
import colorstation.stray.compensation as compensation
from colorstation.solve.frame import SolveOptions, solve_frame
from colorstation.solve.pixels import scaled_intrinsics
from colorstation.station import Station

SCENE = Path(__file__).resolve().parents[2] / "measurements" / "demo" / "two_projectors.toml"
SCALE = 0.1


@pytest.fixture(scope="module")
def demo():
    station = Station(SCENE)
    return station, {name: station.geometry(name, None, SCALE) for name in ("main", "rear")}


class Counter:
    def __init__(self):
        self.calls = 0

    def __call__(self):
        self.calls += 1


def test_the_correspondence_in_blocks_is_the_whole(demo, monkeypatch):
    station, geo = demo
    intr = scaled_intrinsics(station.scene.projectors["rear"].intrinsics, SCALE)
    whole = correspondence.partner_rows(geo["main"], geo["rear"], intr, same_material=False)
    monkeypatch.setattr(correspondence, "BLOCK", 997)
    check = Counter()
    blocks = correspondence.partner_rows(geo["main"], geo["rear"], intr, same_material=False, check=check)
    assert np.array_equal(blocks, whole) and (whole >= 0).sum() > 1000
    assert check.calls == -(-geo["main"].index.size // 997)
    # the split's partners are the same-material ones, without projecting again
    same = correspondence.partner_rows(geo["main"], geo["rear"], intr)
    assert np.array_equal(correspondence.same_material(whole, geo["main"], geo["rear"]), same)


def test_a_solve_in_blocks_is_the_whole_solve(demo, monkeypatch):
    station, geo = demo
    luts = station.luts("rear")
    options = SolveOptions(out_of_gamut="nearest")
    whole = solve_frame(luts, geo["rear"], "red", options)
    monkeypatch.setattr(frame_module, "INVERT_BLOCK", 2048)
    monkeypatch.setattr(frame_module, "FALLBACK_BLOCK", 32)  # multiples of the kernels' own blocks
    check = Counter()
    blocks = solve_frame(luts, geo["rear"], "red", options, check=check)
    assert (whole.mask == 2).sum() > 32  # the red door has out-of-gamut pixels: the fallback runs in blocks
    assert check.calls > geo["rear"].index.size // 2048
    for a, b in ((whole.rgb, blocks.rgb), (whole.mask, blocks.mask), (whole.delta_E, blocks.delta_E)):
        assert np.array_equal(a, b, equal_nan=True)


def test_the_black_level_in_blocks_is_the_whole(demo, monkeypatch):
    station, geo = demo
    whole = station.stray.black_XYZ("main", geo["main"], ["rear"])
    monkeypatch.setattr(compensation, "BLACK_BLOCK", 1000)
    check = Counter()
    blocks = station.stray.black_XYZ("main", geo["main"], ["rear"], check)
    assert np.array_equal(blocks, whole) and (whole[:, 1] > 0).sum() > 1000
    assert check.calls == -(-geo["main"].index.size // 1000)


def test_the_black_level_kernel_matches_its_numpy_reference(demo, monkeypatch):
    """stray.black: the numba pass gives the numpy reference's form factors to the bit (main's hits seen by
    rear, and rear's by main, the demo pair at scale 0.1)."""
    from colorstation.stray import black

    station, geo = demo
    unseen = 0
    for name, other in (("main", "rear"), ("rear", "main")):
        whole = station.stray.black_XYZ(name, geo[name], [other])
        monkeypatch.setattr(compensation, "black_light_kernel", black.black_light_reference)
        reference = station.stray.black_XYZ(name, geo[name], [other])
        monkeypatch.undo()
        assert np.array_equal(whole, reference) and (whole[:, 1] > 0).sum() > 1000
        unseen += int((whole[:, 1] == 0).sum())
    assert unseen > 100  # hits the other does not see


def test_the_solo_solve_blacks_out_whole_fallback_blocks_of_the_overlap_only(demo):
    """The split's solo solve skips the fallback at its overlap (``black_at``) in whole blocks of the nearest
    kernel, so every other pixel's value, and every mask class, is the one of the full solve."""
    station, geo = demo
    luts = station.luts("main")
    options = SolveOptions(out_of_gamut="nearest")
    intr = scaled_intrinsics(station.scene.projectors["rear"].intrinsics, SCALE)
    overlap = correspondence.partner_rows(geo["main"], geo["rear"], intr) >= 0
    whole = solve_frame(luts, geo["main"], "red", options)
    part = solve_frame(luts, geo["main"], "red", options, black_at=overlap)
    assert np.array_equal(whole.mask, part.mask)
    pixels = geo["main"].index
    at = np.zeros(geo["main"].size, dtype=bool)
    at[pixels[overlap]] = True
    at = at.reshape(whole.mask.shape)
    for a, b in ((whole.rgb, part.rgb), (whole.delta_E, part.delta_E)):
        assert np.array_equal(a[~at], b[~at], equal_nan=True)
    changed = np.any(whole.rgb != part.rgb, axis=-1) & at
    assert changed.sum() > 32  # the red door's overlap has whole blocks out of main's gamut
    assert np.all(whole.mask[changed] == 2)
    assert np.allclose(part.rgb[changed], luts.drive(np.zeros((1, 3))).astype(np.float32), atol=1e-6)


def test_the_depth_test_kernel_matches_its_numpy_reference(demo):
    """split.match: the numba pass and the numpy reference give the same partners, with and without the
    material test (the demo pair at scale 0.1, both directions)."""
    from colorstation.geometry.camera import project_points
    from colorstation.split.match import match_kernel, match_reference

    station, geo = demo
    for a, b in (("main", "rear"), ("rear", "main")):
        intr = scaled_intrinsics(station.scene.projectors[b].intrinsics, SCALE)
        ga, gb = geo[a], geo[b]
        row_of_pixel = np.full(gb.size, -1, dtype=np.int64)
        row_of_pixel[gb.index] = np.arange(gb.index.size)
        uv, depth = project_points(intr, gb.pose, ga.point)
        for same in (False, True):
            found = []
            for match in (match_kernel, match_reference):
                out = np.empty(ga.index.size, dtype=np.int64)
                args = (ga.point, ga.normal, ga.material, row_of_pixel, gb.distance, gb.material, gb.pose.position)
                match(uv, depth, *args, gb.width, gb.height, 0.5 * (intr.fx + intr.fy), 0.05, 2.0, same, out)
                found.append(out)
            assert np.array_equal(*found) and (found[0] >= 0).sum() > 1000


def test_the_other_methods_count_only_repair_counts_what_its_whole_repair_does(demo, monkeypatch):
    """solve_overlapping(compare=True): the greedy's repair skips predicting the follower points its fill
    solved; its greedy_solved counts (and the images) are those of the whole repair (the demo at 0.1)."""
    import colorstation.split.overlap as overlap

    station, geo = demo
    options = SolveOptions(out_of_gamut="nearest")
    fast = overlap.solve_overlapping(station, ["main", "rear"], "red", options, scale=SCALE, geometries=geo)
    whole = overlap._pair
    monkeypatch.setattr(overlap, "_pair", lambda *a: whole(*a[:8], False))
    slow = overlap.solve_overlapping(station, ["main", "rear"], "red", options, scale=SCALE, geometries=geo)
    for name in ("main", "rear"):
        assert fast[name].overlap == slow[name].overlap
        assert fast[name].overlap["greedy_solved"] > 0.5 * fast[name].overlap["pixels"]
        assert np.array_equal(fast[name].rgb, slow[name].rgb, equal_nan=True)


def test_the_overlap_counts_what_each_projector_makes_alone_on_any_thread_count(demo, monkeypatch):
    """``alone`` is the solo solve's in-gamut count at the overlap pixels (read before the split writes its
    images into that frame) and ``gained`` the solved pixels among the rest; the preview's passes on one
    thread (``overlap.SINGLE_THREAD_HITS``, the demo at 0.1 is below it) give the images and counts of
    all threads."""
    import colorstation.split.overlap as overlap
    from colorstation.solve.frame import MASK_IN_GAMUT, MASK_OVERLAP

    station, geo = demo
    names = ["main", "rear"]
    options = SolveOptions(out_of_gamut="nearest")
    assert max(g.index.size for g in geo.values()) < overlap.SINGLE_THREAD_HITS
    one = overlap.solve_overlapping(station, names, "red", options, scale=SCALE, geometries=geo, compare=False)
    together = {name: geo[name].pose for name in names}
    for a, b in (names, names[::-1]):
        intr = scaled_intrinsics(station.scene.projectors[b].intrinsics, SCALE)
        pixels = geo[a].index[correspondence.partner_rows(geo[a], geo[b], intr) >= 0]
        solo = station.solve(a, "red", options, geometry=geo[a], together=together).mask.reshape(-1)[pixels]
        solved = one[a].mask.reshape(-1)[pixels] == MASK_OVERLAP
        stats = one[a].overlap
        assert stats["pixels"] == pixels.size and stats["solved"] == solved.sum()
        assert stats["alone"] == np.sum(solo == MASK_IN_GAMUT) > 0
        assert stats["gained"] == np.sum(solved & (solo != MASK_IN_GAMUT))
    monkeypatch.setattr(overlap, "SINGLE_THREAD_HITS", 0)
    every = overlap.solve_overlapping(station, names, "red", options, scale=SCALE, geometries=geo, compare=False)
    for name in names:
        assert every[name].overlap == one[name].overlap
        for image in ("rgb", "mask", "delta_E", "achieved_Lab"):
            assert np.array_equal(getattr(every[name], image), getattr(one[name], image), equal_nan=True)
