"""Robust registration: find misplaced cross-hairs, leave them out, refit.

Each point is judged by where the *other* points put it: its leave-one-out
residual ``e_i = (I − H_ii)⁻¹ r_i`` (r_i the fit residual, H_ii the point's
2×2 block of the hat matrix ``J (JᵀJ)⁻¹ Jᵀ`` of the linearised fit), whose
covariance under placing noise σ (px, per axis) is ``σ² (I − H_ii)⁻¹``. For a
point left out of the fit the residual already is out of sample, with
covariance ``σ² (I + J_i (JᵀJ)⁻¹ J_iᵀ)``. The squared Mahalanobis distance
``d²`` is then χ² with 2 degrees of freedom, and a point with
``d² > −2 ln α`` (α = ``FALSE_ALARM``) is judged misplaced: the worst such
point is left out, the rest refitted, until none is left. σ is the stated
placing noise, or the noise the inliers show when that is larger.

With ``solve_intrinsics`` the lens terms to fit are chosen by the same
leave-one-out residuals (PRESS): fewer distortion terms extrapolate better
from few fiducials, more fit a strong lens better; the candidate with the
smallest sum of squared leave-one-out residuals (PRESS) wins, or a
model with fewer terms whose PRESS is within ``PRESS_MARGIN`` of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.errors import RegistrationError
from colorstation.geometry.camera import Intrinsics
from colorstation.register.fit import MIN_POINTS_PER_FILE, Fit, PointSet, fit

# Chance that a well-placed point is judged misplaced (per point).
FALSE_ALARM = 1e-4
D2_THRESHOLD = -2.0 * np.log(FALSE_ALARM)
# Median of the length of a 2-D normal residual with unit per-axis σ: sqrt(2 ln 2).
RAYLEIGH_MEDIAN = np.sqrt(2.0 * np.log(2.0))
# Lens models tried with solve_intrinsics, fewest terms first; terms not listed
# keep the scene's values.
LENS_MODELS = (
    ("fx", "fy", "cx", "cy"),
    ("fx", "fy", "cx", "cy", "k1"),
    ("fx", "fy", "cx", "cy", "k1", "k2"),
    ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"),
)
# A richer lens must predict the held-out points this much better to be chosen:
# PRESS from ~16-50 points scatters by ±10-20 %, and extra terms extrapolate worse.
PRESS_MARGIN = 1.15
# The model that decides which points are misplaced before the lens model is chosen.
SCREENING_MODEL = LENS_MODELS[2]


@dataclass(frozen=True)
class PointVerdict:
    """How one placement fits.

    Attributes
    ----------
    file, name : str
        The points file's stem and the fiducial's name.
    reprojection_px : float
        |placed − predicted| of the final fit, px.
    loo_px : float
        Distance from where the other points put it (leave-one-out), px.
    d : float
        That distance in units of its expected spread (Mahalanobis).
    used : bool
        False when judged misplaced and left out of the fit.
    """

    file: str
    name: str
    reprojection_px: float
    loo_px: float
    d: float
    used: bool


@dataclass(frozen=True)
class Registration:
    """Result of :func:`register`.

    Attributes
    ----------
    fit : Fit
        Final poses and lens.
    points : list of PointVerdict
        Every placement of every file, in file order.
    sigma_px : float
        Placing noise used to judge points (px, per axis).
    lens_model : tuple of str
        The lens terms fitted (empty: poses only).
    press : dict
        Sum of squared leave-one-out residuals (px²) per tried lens model.
    """

    fit: Fit
    points: list
    sigma_px: float
    lens_model: tuple
    press: dict

    @property
    def misplaced(self) -> list:
        return [p for p in self.points if not p.used]

    def messages(self) -> list[str]:
        """One line per misplaced point, for the operator."""
        return [
            f"{p.name} ({p.file}) is {p.loo_px:.1f} px from where the others put it: place it again"
            for p in self.misplaced
        ]


def judge(f: Fit, used: list, sigma: float) -> tuple[list, list, float]:
    """Leave-one-out residuals (n_i, 2), d² (n_i,) per set, and the noise the inliers show (px)."""
    rows = np.concatenate([J[u].reshape(-1, J.shape[2]) for J, u in zip(f.jacobians, used, strict=True)])
    cov = np.linalg.pinv(rows.T @ rows)
    loo, d2, white = [], [], []
    for r, J, u in zip(f.residuals, f.jacobians, used, strict=True):
        H = np.einsum("nip,pq,njq->nij", J, cov, J)
        eye = np.eye(2)
        # in-sample points: residual inflated by (I − H)⁻¹; out-of-sample: prediction spread I + H
        M = np.where(u[:, None, None], eye - H, eye + H)
        M_inv = np.linalg.inv(M)
        e = np.where(u[:, None], np.einsum("nij,nj->ni", np.where(u[:, None, None], M_inv, eye), r), r)
        # d² = eᵀ Cov(e)⁻¹ e / σ²; Cov(e)/σ² is (I − H)⁻¹ in sample, I + H out of sample
        precision = np.where(u[:, None, None], M, M_inv)
        q = np.einsum("ni,nij,nj->n", e, precision, e)
        loo.append(e)
        d2.append(q / sigma**2)
        white.append(np.sqrt(np.maximum(q[u], 0.0)))
    white = np.concatenate(white)
    shown = float(np.median(white) / RAYLEIGH_MEDIAN) if white.size else 0.0
    return loo, d2, shown


def _robust_fit(sets, guess, free, sigma, used=None):
    """Leave out the worst misplaced point until none is left; one re-admission pass."""
    used = [np.ones(len(s.names), bool) for s in sets] if used is None else [u.copy() for u in used]
    f = fit(sets, guess, free, used)
    readmitted = False
    while True:
        loo, d2, shown = judge(f, used, sigma)
        s_eff = max(sigma, shown)
        scaled = [q * (sigma / s_eff) ** 2 for q in d2]
        worst = max(
            ((q[k], i, k) for i, (q, u) in enumerate(zip(scaled, used, strict=True)) for k in np.flatnonzero(u)),
            default=None,
        )
        if worst is not None and worst[0] > D2_THRESHOLD and used[worst[1]].sum() > _min_used(sets, free):
            used[worst[1]][worst[2]] = False
            f = fit(sets, guess, free, used, start=f)
            continue
        # re-admit only what agrees at the stated noise: a noise inflated by a poor
        # intermediate fit must not let a misplaced point back in
        back = [(~u) & (q <= D2_THRESHOLD) for q, u in zip(d2, used, strict=True)]
        if readmitted or not any(b.any() for b in back):
            return f, used, loo, scaled, s_eff
        readmitted = True
        used = [u | b for u, b in zip(used, back, strict=True)]
        f = fit(sets, guess, free, used, start=f)


def _min_used(sets, free) -> int:
    """Fewest used points a file may keep: enough for its pose and its share of the lens."""
    return max(MIN_POINTS_PER_FILE, int(np.ceil(len(free) / (2 * len(sets)))) + 3)


def _press(loo, used) -> float:
    """Sum of squared leave-one-out residuals of the used points (px²)."""
    return float(sum(np.sum(e[u] ** 2) for e, u in zip(loo, used, strict=True)))


def _parsimonious(press: dict) -> tuple:
    """The fewest lens terms whose PRESS is within ``PRESS_MARGIN`` of the best (models in ``LENS_MODELS`` order)."""
    if not press:
        return ()
    best = min(press.values())
    return tuple(next(k for k, v in press.items() if v <= best * PRESS_MARGIN).split())


def register(
    sets: list[PointSet], guess: Intrinsics, *, solve_intrinsics: bool = False, sigma_px: float = 0.4
) -> Registration:
    """Robust registration of one projector from its points files.

    Parameters
    ----------
    sets : list of PointSet
        One per points file (one projector pose each).
    guess : Intrinsics
        The scene's lens: kept as is without ``solve_intrinsics``, else the first guess.
    solve_intrinsics : bool
        Fit fx, fy, cx, cy and distortion shared by all sets.
    sigma_px : float
        Placing noise of the operator, px per axis.
    """
    if not sets:
        raise RegistrationError("no points file given", key="--points", expected="at least one points CSV")
    if not sigma_px > 0:
        raise RegistrationError(f"placing noise {sigma_px!r}", key="--placing-noise", expected="a number of px > 0")
    press = {}
    if not solve_intrinsics:
        model = ()
        f, used, loo, d2, s_eff = _robust_fit(sets, guess, (), sigma_px)
    else:
        _, screened, _, _, _ = _robust_fit(sets, guess, SCREENING_MODEL, sigma_px)
        n_used = sum(int(u.sum()) for u in screened)
        for candidate in LENS_MODELS:
            if 2 * n_used <= 6 * len(sets) + len(candidate):
                continue
            loo, _, _ = judge(fit(sets, guess, candidate, screened), screened, sigma_px)
            press[" ".join(candidate)] = _press(loo, screened)
        model = _parsimonious(press)
        f, used, loo, d2, s_eff = _robust_fit(sets, guess, model, sigma_px, screened)
    points = []
    for s, r, e, q, u in zip(sets, f.residuals, loo, d2, used, strict=True):
        for k, name in enumerate(s.names):
            points.append(
                PointVerdict(
                    s.label,
                    name,
                    float(np.hypot(*r[k])),
                    float(np.hypot(*e[k])),
                    float(np.sqrt(max(q[k], 0.0))),
                    bool(u[k]),
                )
            )
    return Registration(f, points, s_eff, model, press)
