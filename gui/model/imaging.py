"""Display images of a solved frame (Qt-free numpy): appearance, drive, ΔE heat map,
and the out-of-gamut overlay (hatch and outline).

All images are ``(h, w, 3) uint8`` sRGB at the frame's resolution. Lab values are
shown relative to the scene's reference white, adapted to D65 with the Bradford
transform for an sRGB monitor; out-of-range colours are clipped (the review
monitor shows an approximation, the projector shows the real thing).
"""

from __future__ import annotations

from functools import lru_cache

import colour
import numpy as np

from colorstation.solve.frame import MASK_FALLBACK, MASK_OFF, MASK_OVERLAP

DISPLAY_MODES = {
    "appearance": "Appearance (achieved colour)",
    "drive": "Projector drive RGB",
    "heatmap": "ΔE heat map",
    "indirect": "Indirect light share (interreflection)",
}
INDIRECT_SHARE_MAX = 0.5  # indirect Y / total Y at the top of the indirect-share colour scale
BACKGROUND = np.array([58, 61, 66], np.uint8)  # off the object: a neutral grey, not black
FALLBACK_COLOUR = np.array([255, 0, 200], np.uint8)  # magenta: no paint looks like it
OVERLAP_COLOUR = np.array([0, 220, 255], np.uint8)
DEFAULT_DE_MAX = 10.0  # ΔE at the top of the heat-map scale
HATCH_PERIOD = 20  # projector pixels per hatch stripe pair (≈ 13 screen px when fitted)
HEAT_MODES = ("heatmap", "indirect")  # modes drawn through the heat map: no hatch over them

_SRGB = colour.RGB_COLOURSPACES["sRGB"]  # IEC 61966-2-1: D65 white, its XYZ → linear RGB matrix
_D65 = colour.xy_to_XYZ(_SRGB.whitepoint)
# Inferno control points (matplotlib, CC0), sampled evenly: dark for ΔE 0, yellow at the top.
_INFERNO = np.array(
    [
        [0, 0, 4],
        [40, 11, 84],
        [101, 21, 110],
        [159, 42, 99],
        [212, 72, 66],
        [245, 125, 21],
        [250, 193, 39],
        [252, 255, 164],
    ],
    float,
)
HEAT_LUT = (
    np.stack(
        [np.interp(np.linspace(0, 1, 256), np.linspace(0, 1, len(_INFERNO)), _INFERNO[:, c]) for c in range(3)], axis=1
    )
    .round()
    .astype(np.uint8)
)


@lru_cache(maxsize=8)
def _Lab_white_to_sRGB(XYZ_n: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Relative white (3,) and the matrix (3, 3) from relative XYZ under it to linear sRGB."""
    white = np.asarray(XYZ_n, dtype=np.float64) / XYZ_n[1]
    adapt = colour.adaptation.matrix_chromatic_adaptation_VonKries(white, _D65, transform="Bradford")
    return white.astype(np.float32), (_SRGB.matrix_XYZ_to_RGB @ adapt).astype(np.float32)


def _srgb_encode(linear: np.ndarray) -> np.ndarray:
    return colour.models.eotf_inverse_sRGB(np.clip(linear, 0.0, 1.0))


# Linear light 0…1 in 4096 steps → 8-bit sRGB; a step is < 1 code value everywhere.
_ENCODE_LUT = (_srgb_encode(np.linspace(0.0, 1.0, 4096)) * 255 + 0.5).astype(np.uint8)


def Lab_to_sRGB(Lab: np.ndarray, XYZ_n) -> np.ndarray:
    """CIELAB (…, 3) against white ``XYZ_n`` (3,) → encoded sRGB (…, 3) float 0…1."""
    white, matrix = _Lab_white_to_sRGB(tuple(float(x) for x in XYZ_n))
    return _srgb_encode(_Lab_to_linear(np.asarray(Lab, dtype=np.float32), white, matrix))


def Lab_to_sRGB8(Lab: np.ndarray, XYZ_n) -> np.ndarray:
    """As :func:`Lab_to_sRGB`, as uint8 through a 4096-step table (the image path)."""
    white, matrix = _Lab_white_to_sRGB(tuple(float(x) for x in XYZ_n))
    linear = _Lab_to_linear(np.asarray(Lab, dtype=np.float32), white, matrix)
    np.nan_to_num(linear, copy=False)
    np.clip(linear, 0.0, 1.0, out=linear)
    return _ENCODE_LUT[(linear * 4095 + 0.5).astype(np.int32)]


def _Lab_to_linear(Lab: np.ndarray, white: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    fy = (Lab[..., 0] + 16) / 116
    f = np.stack([fy + Lab[..., 1] / 500, fy, fy - Lab[..., 2] / 200], axis=-1)
    delta = np.float32(6 / 29)
    rel = np.where(f > delta, f * f * f, 3 * delta**2 * (f - np.float32(4 / 29))) * white
    # (n, 3) × (3, 3) by hand: a BLAS call here would start OpenBLAS threads that fight the workers
    return np.stack([rel[..., 0] * m[0] + rel[..., 1] * m[1] + rel[..., 2] * m[2] for m in matrix], axis=-1)


def _on_object(frame) -> np.ndarray:
    """Flat indices (n,) of the frame's pixels on the object."""
    return np.flatnonzero(frame.mask.reshape(-1) != MASK_OFF)


def _image(frame, fill: np.ndarray) -> np.ndarray:
    h, w = frame.mask.shape
    out = np.empty((h * w, 3), np.uint8)
    out[:] = fill
    return out


def drive_to_uint8(rgb: np.ndarray) -> np.ndarray:
    """Drive values 0…1 (n, 3) → uint8 (NaN → 0)."""
    return (np.clip(np.nan_to_num(rgb), 0, 1) * 255 + 0.5).astype(np.uint8)


def drive_image(frame) -> np.ndarray:
    """What the projector emits: drive RGB as 8-bit, black off the object."""
    on = _on_object(frame)
    out = _image(frame, np.zeros(3, np.uint8))
    out[on] = drive_to_uint8(frame.rgb.reshape(-1, 3)[on])
    return out.reshape(*frame.mask.shape, 3)


def heat_colours(delta_E: np.ndarray, de_max: float) -> np.ndarray:
    """ΔE (n,) through the inferno map, 0 … ``de_max`` (saturating) → (n, 3) uint8."""
    de = np.nan_to_num(delta_E, nan=0.0)
    return HEAT_LUT[np.clip(de * (255 / de_max), 0, 255).astype(np.uint8)]


def heat_image(frame, de_max: float = DEFAULT_DE_MAX) -> np.ndarray:
    """Predicted ΔE as a heat map; grey off the object."""
    on = _on_object(frame)
    out = _image(frame, BACKGROUND)
    out[on] = heat_colours(frame.delta_E.reshape(-1)[on], de_max)
    return out.reshape(*frame.mask.shape, 3)


def appearance_image(frame, XYZ_n) -> np.ndarray:
    """The achieved colour on the object as sRGB; grey off the object."""
    on = _on_object(frame)
    out = _image(frame, BACKGROUND)
    out[on] = Lab_to_sRGB8(frame.achieved_Lab.reshape(-1, 3)[on], XYZ_n)
    return out.reshape(*frame.mask.shape, 3)


def indirect_share(frame, XYZ_n, index: np.ndarray) -> np.ndarray:
    """Indirect Y / total Y (n,) at flat pixels ``index``: how much of the light there the mock-up
    throws on itself (``frame.indirect_Y``; 0 where interreflection is off). The total is the
    achieved colour's Y (eq. 4–5 with the room and the stray light), from its L*."""
    if frame.indirect_Y is None:
        return np.zeros(index.size, np.float32)
    fy = (frame.achieved_Lab.reshape(-1, 3)[index, 0] + 16) / 116
    delta = np.float32(6 / 29)
    Y = np.where(fy > delta, fy**3, 3 * delta**2 * (fy - np.float32(4 / 29))) * np.float32(XYZ_n[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        share = frame.indirect_Y.reshape(-1)[index] / Y
    return np.where(Y > 0, share, 0.0).astype(np.float32)


def indirect_image(frame, XYZ_n) -> np.ndarray:
    """Each pixel's indirect share through the heat map, 0 … INDIRECT_SHARE_MAX; grey off the object."""
    on = _on_object(frame)
    out = _image(frame, BACKGROUND)
    out[on] = heat_colours(indirect_share(frame, XYZ_n, on), INDIRECT_SHARE_MAX)
    return out.reshape(*frame.mask.shape, 3)


def base_image(frame, mode: str, XYZ_n, de_max: float = DEFAULT_DE_MAX) -> np.ndarray:
    if mode == "indirect":
        return indirect_image(frame, XYZ_n)
    if mode == "appearance":
        return appearance_image(frame, XYZ_n)
    if mode == "drive":
        return drive_image(frame)
    if mode == "heatmap":
        return heat_image(frame, de_max)
    raise ValueError(f"unknown display mode {mode!r}; expected one of {sorted(DISPLAY_MODES)}")


def region_edge(region: np.ndarray) -> np.ndarray:
    """Pixels of ``region`` (h, w) bool with a 4-neighbour outside it (or at the border)."""
    padded = np.pad(region, 1, constant_values=False)
    interior = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    return region & ~interior


def hatch(shape: tuple[int, int], scale: float) -> np.ndarray:
    """Diagonal stripes (h, w) bool, ``HATCH_PERIOD`` projector pixels per stripe pair (read-only)."""
    return _hatch(tuple(shape), max(4, int(round(HATCH_PERIOD * scale))))


@lru_cache(maxsize=4)
def _hatch(shape: tuple[int, int], period: int) -> np.ndarray:
    v, u = np.indices(shape)
    stripes = ((u + v) % period) < period // 2
    stripes.setflags(write=False)
    return stripes


def compose(
    frame, mode: str, XYZ_n: np.ndarray, scale: float = 1.0, overlay: bool = True, de_max: float = DEFAULT_DE_MAX
) -> np.ndarray:
    """The 2D view's image: ``mode`` plus, with ``overlay``, out-of-gamut pixels hatched
    (not in heat-map mode, whose colours already say it) and outlined, overlap outlined.

    ``scale`` is the frame's resolution relative to the projector's, so stripes keep
    their size on screen between the preview and the full-resolution frame.
    """
    image = base_image(frame, mode, XYZ_n, de_max)
    if not overlay:
        return image
    fallback = frame.mask == MASK_FALLBACK
    if mode not in HEAT_MODES:
        stripes = fallback & hatch(fallback.shape, scale)
        image[stripes] = (0.35 * image[stripes] + 0.65 * FALLBACK_COLOUR).astype(np.uint8)
    edge = region_edge(fallback)
    if scale >= 0.75:  # two pixels wide at full resolution
        edge |= region_edge(fallback & ~edge)
    image[edge] = FALLBACK_COLOUR
    image[region_edge(frame.mask == MASK_OVERLAP)] = OVERLAP_COLOUR
    return image


def surface_colours(frame, index: np.ndarray, mode: str, XYZ_n, de_max: float = DEFAULT_DE_MAX) -> np.ndarray:
    """Colours (n, 3) uint8 of the flat pixels ``index`` (on the object) for the 3D view:
    the mode's colour, solid magenta where out of gamut (except in heat-map mode)."""
    if mode == "heatmap":
        return heat_colours(frame.delta_E.reshape(-1)[index], de_max)
    if mode == "indirect":
        return heat_colours(indirect_share(frame, XYZ_n, index), INDIRECT_SHARE_MAX)
    if mode == "drive":
        colours = drive_to_uint8(frame.rgb.reshape(-1, 3)[index])
    else:
        colours = Lab_to_sRGB8(frame.achieved_Lab.reshape(-1, 3)[index], XYZ_n)
    colours[frame.mask.reshape(-1)[index] == MASK_FALLBACK] = FALLBACK_COLOUR
    return colours


def pixel_readout(frame, u: int, v: int) -> dict | None:
    """Values at frame pixel (u, v): mask class, desired/achieved Lab, drive RGB, ΔE; None outside."""
    h, w = frame.mask.shape
    if not (0 <= u < w and 0 <= v < h):
        return None
    return {
        "mask": int(frame.mask[v, u]),
        "desired_Lab": frame.desired_Lab[v, u].astype(float),
        "achieved_Lab": frame.achieved_Lab[v, u].astype(float),
        "rgb": frame.rgb[v, u].astype(float),
        "delta_E": float(frame.delta_E[v, u]),
        "indirect_Y": None if frame.indirect_Y is None else float(frame.indirect_Y[v, u]),
    }
