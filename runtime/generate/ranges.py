"""The generator's ranges and the train/test split (docs/generator.md lists every number here).

Every sampled quantity that tells scenes apart is drawn from bins, and the two splits own disjoint
bins, so a test scene differs from every train scene by construction, not only by seed:

- sizes: each size key's factor over the type default is in 5 % bins (furniture: 4 % bins); train
  owns the even bins, test the odd ones;
- colours: named colours from two disjoint sets, random RGB colours with hues in alternating 10°
  bands;
- layout: object centres on a checkerboard of 5 cm cells (train the even cells, test the odd ones),
  yaws in alternating bins (15° for movable objects, 10° about facing the robot for furniture, hooks),
  light azimuth in alternating 30° bins.

All samplers are pure functions of a numpy Generator and the split name.
"""
from __future__ import annotations

import colorsys
import math

import numpy as np

from bridgeact.spec import NAMED_COLORS, TYPE_SIZES
from bridgeact.spec.catalogue import nearest_color_name

SPLITS = ("train", "test")

# --- sizes ---------------------------------------------------------------------------------------
MOVABLE_SCALE, MOVABLE_BIN = (0.75, 1.25), 0.05  # ±25 % in 5 % bins
FURNITURE_SCALE, FURNITURE_BIN = (0.8, 1.2), 0.04  # ±20 % in 4 % bins (oven, cabinet, drawer, hook, button)
FURNITURE = ("oven", "cabinet", "drawer")
FIXED_SCALED = FURNITURE + ("hook", "button")

# --- colours -------------------------------------------------------------------------------------
NAMED_SETS = {"train": ("red", "green", "blue", "yellow", "white", "black", "brown"),
              "test": ("orange", "purple", "pink", "cyan", "magenta", "gray")}
HUE_BAND_DEG = 10.0  # RGB hues: train owns bands [0, 10), [20, 30), ...; test [10, 20), [30, 40), ...
RGB_SAT, RGB_VAL = (0.55, 0.9), (0.55, 0.95)
RGB_SHARE = 0.4  # share of objects with a random RGB colour (the rest: a named colour)
# fruit get natural hues (degrees, HSV), drawn inside the split's bands
FRUIT_HUES = {"apple": ((0.0, 20.0), (60.0, 110.0)), "orange": ((20.0, 40.0),), "banana": ((45.0, 60.0),)}

# --- layout --------------------------------------------------------------------------------------
CELL_M = 0.05  # checkerboard cell: train owns cells with (i + j) even, test (i + j) odd
MOVABLE_YAW_BIN = 15.0  # any yaw, in alternating 15° bins
FACING_YAW_DEG, FACING_YAW_BIN = 30.0, 10.0  # furniture/hooks: ±30° about facing the robot, 10° bins
LIGHT_AZ_BIN, LIGHT_ELEV = 30.0, (35.0, 75.0)

# where object centres may stand (xy distance from the base, bearing from +x), inside the loader's reach
MOVABLE_REACH = {"r": (0.28, 0.78), "bearing_deg": (-65.0, 65.0), "abs_y": 0.42}
FURNITURE_REACH = {"r": (0.55, 0.95), "bearing_deg": (-35.0, 35.0), "abs_y": 0.42}
HOOK_REACH = {"r": (0.45, 0.75), "bearing_deg": (-45.0, 45.0), "abs_y": 0.40}
BUTTON_REACH = {"r": (0.30, 0.75), "bearing_deg": (-60.0, 60.0), "abs_y": 0.42}

# --- camera and sensing --------------------------------------------------------------------------
CAMERA_JITTER_M, CAMERA_JITTER_DEG = 0.05, 5.0
DEPTH_NOISE_M = (0.0, 0.003)


def check_split(split: str) -> int:
    if split not in SPLITS:
        raise ValueError(f"`split` must be one of {', '.join(SPLITS)}, got {split!r}")
    return SPLITS.index(split)


def _in_split_bin(value: float, start: float, width: float, split: str) -> bool:
    return int(math.floor((value - start) / width + 1e-9)) % 2 == check_split(split)


BIN_MARGIN = 0.1  # values keep this share of a bin's width from its edges (so rounding never crosses one)


def binned(rng: np.random.Generator, lo: float, hi: float, width: float, split: str) -> float:
    """A value in [lo, hi) from the split's bins ([lo, lo + w) train, [lo + w, lo + 2w) test, ...)."""
    n = int(round((hi - lo) / width))
    own = [k for k in range(n) if k % 2 == check_split(split)]
    k = own[int(rng.integers(len(own)))]
    return float(lo + width * (k + BIN_MARGIN + (1 - 2 * BIN_MARGIN) * rng.random()))


def size(rng: np.random.Generator, type_: str, split: str) -> dict[str, float]:
    """Each size key of the type scaled by a factor from the split's bins (walls kept)."""
    lo, hi, w = (*FURNITURE_SCALE, FURNITURE_BIN) if type_ in FIXED_SCALED else (*MOVABLE_SCALE, MOVABLE_BIN)
    out = {}
    for k, v in TYPE_SIZES[type_].items():
        out[k] = v if k == "wall" else round(v * binned(rng, lo, hi, w, split), 4)
    return out


def in_split_cell(x: float, y: float, split: str) -> bool:
    i, j = math.floor(x / CELL_M), math.floor(y / CELL_M)
    return (i + j) % 2 == check_split(split)


def position(rng: np.random.Generator, reach: dict, split: str, tries: int = 64) -> tuple[float, float] | None:
    """A centre (x, y) in the reach band (uniform in area) on one of the split's cells, or None."""
    r0, r1 = reach["r"]
    b0, b1 = np.radians(reach["bearing_deg"])
    for _ in range(tries):
        r = math.sqrt(rng.uniform(r0 * r0, r1 * r1))
        b = rng.uniform(b0, b1)
        x, y = round(r * math.cos(b), 4), round(r * math.sin(b), 4)
        clear = min(x % CELL_M, -x % CELL_M, y % CELL_M, -y % CELL_M) > 0.001  # 1 mm inside the cell
        if abs(y) <= reach["abs_y"] and clear and in_split_cell(x, y, split):
            return x, y
    return None


def movable_yaw(rng: np.random.Generator, split: str) -> float:
    return round(binned(rng, -180.0, 180.0, MOVABLE_YAW_BIN, split), 2)


def facing_yaw(rng: np.random.Generator, x: float, y: float, split: str) -> float:
    """Yaw (deg) of a fixed object whose front (local −x) faces the robot, turned ±30° in split bins."""
    face = math.degrees(math.atan2(y, x))
    return round(face + binned(rng, -FACING_YAW_DEG, FACING_YAW_DEG, FACING_YAW_BIN, split), 2)


def _hue_rgb(rng: np.random.Generator, hue_deg: float) -> list[float]:
    s, v = rng.uniform(*RGB_SAT), rng.uniform(*RGB_VAL)
    return [round(c, 3) for c in colorsys.hsv_to_rgb((hue_deg % 360.0) / 360.0, s, v)]


def _hue_in_split(rng: np.random.Generator, ranges: tuple[tuple[float, float], ...], split: str) -> float:
    bands = []
    for lo, hi in ranges:
        k0, k1 = int(math.floor(lo / HUE_BAND_DEG)), int(math.ceil(hi / HUE_BAND_DEG))
        bands += [(max(lo, k * HUE_BAND_DEG), min(hi, (k + 1) * HUE_BAND_DEG))
                  for k in range(k0, k1) if k % 2 == check_split(split)]
    lo, hi = bands[int(rng.integers(len(bands)))]
    m = BIN_MARGIN * HUE_BAND_DEG  # the rgb is written to 3 decimals: keep clear of the band's edges
    return float(rng.uniform(lo + m, hi - m))


def color(rng: np.random.Generator, split: str, shape: str | None = None,
          avoid: tuple[str, ...] = ()) -> tuple[str | list[float], str] | None:
    """(the YAML `color` value, its colour word) from the split's colours, the word not in `avoid`
    (None when no draw finds one); fruit (`shape`) get an RGB colour of a natural hue."""
    for _ in range(64):
        if shape is not None:
            rgb = _hue_rgb(rng, _hue_in_split(rng, FRUIT_HUES[shape], split))
            out: str | list[float] = rgb
        elif rng.random() < RGB_SHARE:
            rgb = _hue_rgb(rng, _hue_in_split(rng, ((0.0, 360.0),), split))
            out = rgb
        else:
            names = NAMED_SETS[split]
            out = names[int(rng.integers(len(names)))]
            rgb = list(NAMED_COLORS[out])
        word = nearest_color_name(rgb) if isinstance(out, list) else str(out)
        if word not in avoid:
            return out, word
    return None


def light(rng: np.random.Generator, split: str) -> list[float]:
    """Unit direction from the table toward the light: azimuth in the split's 30° bins."""
    az = math.radians(binned(rng, 0.0, 360.0, LIGHT_AZ_BIN, split))
    el = math.radians(rng.uniform(*LIGHT_ELEV))
    return [round(math.cos(el) * math.cos(az), 4), round(math.cos(el) * math.sin(az), 4), round(math.sin(el), 4)]


def camera(rng: np.random.Generator, base_eye, look_at) -> dict:
    """The camera moved up to ±5 cm per axis and its view direction turned up to ±5° (yaw and pitch)."""
    eye = np.asarray(base_eye, float) + rng.uniform(-CAMERA_JITTER_M, CAMERA_JITTER_M, 3)
    v = np.asarray(look_at, float) - eye
    yaw, pitch = np.radians(rng.uniform(-CAMERA_JITTER_DEG, CAMERA_JITTER_DEG, 2))
    c, s = math.cos(yaw), math.sin(yaw)
    v = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
    horiz = math.hypot(v[0], v[1])
    el = math.atan2(v[2], horiz) + pitch
    n = float(np.linalg.norm(v))
    v = np.array([v[0] / horiz * math.cos(el), v[1] / horiz * math.cos(el), math.sin(el)]) * n
    return {"position": [round(float(x), 4) for x in eye], "look_at": [round(float(x), 4) for x in eye + v],
            "depth_noise_m": round(float(rng.uniform(*DEPTH_NOISE_M)), 4)}
