"""Robust registration on simulated placements: misplaced points found, content lands within the goal."""

import numpy as np
import pytest

from colorstation.errors import RegistrationError
from colorstation.register.fit import LENS_TERMS, PointSet, fit
from colorstation.register.robust import register
from colorstation.simulate.registration import landing_error, simulate_registration

# The goal at unused check points, 1.6-2.2 m throw, 0.4 px placing noise.
GOAL_MEAN_MM, GOAL_MAX_MM = 0.6, 2.0
SEEDS = range(6)


def _landing_mm(sim, fitted):
    errors = [
        landing_error(sim.lens, sim.poses[i], fitted.intrinsics, fitted.poses[i], *sim.checks[i]) * 1000.0
        for i in range(len(sim.poses))
    ]
    return np.concatenate(errors)


def test_exact_placements_recover_the_true_pose():
    sim = simulate_registration(0, n_files=1, noise_px=0.0, n_misplaced=0)
    reg = register(sim.sets, sim.lens)
    pose = reg.fit.poses[0]
    np.testing.assert_allclose(pose.position, sim.poses[0].position, atol=1e-7)
    np.testing.assert_allclose(pose.rotation, sim.poses[0].rotation, atol=1e-8)
    assert all(p.used and p.reprojection_px < 1e-6 for p in reg.points)


def test_exact_placements_recover_the_true_lens():
    sim = simulate_registration(1, n_files=3, noise_px=0.0, n_misplaced=0)
    reg = register(sim.sets, sim.guess, solve_intrinsics=True)
    assert set(reg.lens_model) >= {"fx", "fy", "cx", "cy", "k1", "k2"}
    lens = reg.fit.intrinsics
    np.testing.assert_allclose(
        [lens.fx, lens.fy, lens.cx, lens.cy], [sim.lens.fx, sim.lens.fy, sim.lens.cx, sim.lens.cy], atol=0.5
    )
    assert _landing_mm(sim, reg.fit).max() < 0.05


@pytest.mark.parametrize("seed", SEEDS)
def test_pose_with_the_scene_lens_lands_within_the_goal(seed):
    sim = simulate_registration(seed, n_files=1)
    reg = register(sim.sets, sim.lens)
    assert {(p.file, p.name) for p in reg.misplaced} == set(sim.misplaced)
    mm = _landing_mm(sim, reg.fit)
    assert mm.mean() <= GOAL_MEAN_MM and mm.max() <= GOAL_MAX_MM, (mm.mean(), mm.max())
    # the plain least-squares fit over all points, misplaced one included, misses the goal
    plain = _landing_mm(sim, fit(sim.sets, sim.lens))
    assert plain.mean() > 2 * mm.mean()


@pytest.mark.parametrize("seed", SEEDS)
def test_solved_lens_from_three_poses_lands_within_the_goal(seed):
    sim = simulate_registration(seed, n_files=3)
    reg = register(sim.sets, sim.guess, solve_intrinsics=True)
    assert {(p.file, p.name) for p in reg.misplaced} == set(sim.misplaced)
    mm = _landing_mm(sim, reg.fit)
    assert mm.mean() <= GOAL_MEAN_MM and mm.max() <= GOAL_MAX_MM, (mm.mean(), mm.max())
    plain = _landing_mm(sim, fit(sim.sets, sim.guess, LENS_TERMS))
    assert plain.mean() > 1.5 * mm.mean()


def test_message_names_the_misplaced_point_and_its_distance():
    sim = simulate_registration(2, n_files=1)
    reg = register(sim.sets, sim.lens)
    (label, name), (message,) = sim.misplaced[0], reg.messages()
    assert message.startswith(f"{name} ({label}) is ") and message.endswith(
        "px from where the others put it: place it again"
    )
    (verdict,) = reg.misplaced
    assert 8.0 - 1.5 < verdict.loo_px < 25.0 + 1.5  # the simulated jump, within the others' spread
    assert verdict.reprojection_px == pytest.approx(verdict.loo_px)  # left out: its residual is out of sample


def test_well_placed_points_are_not_flagged():
    sims = [simulate_registration(seed, n_files=1, n_misplaced=0) for seed in range(8)]
    assert sum(len(register(sim.sets, sim.lens).misplaced) for sim in sims) == 0


def test_two_misplaced_points_in_one_file_are_both_found():
    sim = simulate_registration(4, n_files=1, n_points=20, n_misplaced=2)
    reg = register(sim.sets, sim.lens)
    assert {(p.file, p.name) for p in reg.misplaced} == set(sim.misplaced)


def test_sloppier_placing_than_stated_raises_the_noise_not_the_alarms():
    sim = simulate_registration(5, n_files=1, noise_px=1.0, n_misplaced=0)
    reg = register(sim.sets, sim.lens, sigma_px=0.4)
    assert reg.sigma_px > 0.6
    assert len(reg.misplaced) <= 1


def test_too_few_points_is_a_clear_error():
    sim = simulate_registration(0, n_files=1, n_misplaced=0)
    s = sim.sets[0]
    few = PointSet(s.label, s.names[:5], s.uv[:5], s.xyz[:5], "few.csv")
    with pytest.raises(RegistrationError, match="few.csv.*only 5 usable points.*at least 6"):
        register([few], sim.lens)


def test_a_lens_needs_enough_points_for_its_terms():
    sim = simulate_registration(0, n_files=1, n_points=7, n_misplaced=0)
    reg = register(sim.sets, sim.guess, solve_intrinsics=True)
    # 14 observations cannot carry 6 pose + 9 lens unknowns: the richest model is not tried
    assert " ".join(LENS_TERMS) not in reg.press
