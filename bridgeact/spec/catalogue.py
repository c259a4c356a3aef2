"""The object catalogue's tables: types, default sizes, masses, colours, type families.

Pure Python (no numpy, no simulator): the scenario loader, the world builder, the planner and the
grounders all read the catalogue from here. Units: metres, kilograms; colours are RGB in 0..1.
"""
from __future__ import annotations

# type → default size parameters (metres). Every key is optional in YAML;
# unknown keys are errors. `footprint` gives the table-contact radius used for
# overlap and reach checks.
TYPE_SIZES: dict[str, dict[str, float]] = {
    "block": {"x": 0.045, "y": 0.045, "z": 0.045},
    "cup": {"radius": 0.032, "height": 0.09, "wall": 0.005},
    "mug": {"radius": 0.04, "height": 0.09, "wall": 0.005, "handle": 0.035},
    "bowl": {"radius": 0.075, "height": 0.05, "wall": 0.006},
    "plate": {"radius": 0.09, "height": 0.015},
    "basket": {"x": 0.18, "y": 0.14, "z": 0.08, "wall": 0.006},
    "bottle": {"radius": 0.03, "height": 0.2, "wall": 0.004},
    "oven": {"x": 0.3, "y": 0.4, "z": 0.3},
    "cabinet": {"x": 0.3, "y": 0.35, "z": 0.4},
    "drawer": {"x": 0.3, "y": 0.35, "z": 0.2},
    "knife": {"length": 0.22, "blade_height": 0.03},
    "fruit": {"radius": 0.035},
    "button": {"radius": 0.03, "height": 0.03},
    "hook": {"height": 0.3, "peg_length": 0.1},
}

# Default masses (kg) and lateral friction per type.
TYPE_MASS: dict[str, float] = {
    "block": 0.1, "cup": 0.12, "mug": 0.2, "bowl": 0.25, "plate": 0.3, "basket": 0.3,
    "bottle": 0.2, "oven": 8.0, "cabinet": 8.0, "drawer": 8.0, "knife": 0.08,
    "fruit": 0.15, "button": 0.5, "hook": 1.0,
}
DEFAULT_FRICTION = 0.9

NAMED_COLORS: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.12, 0.1), "green": (0.15, 0.7, 0.2), "blue": (0.12, 0.3, 0.85),
    "yellow": (0.95, 0.85, 0.1), "orange": (0.98, 0.55, 0.1), "purple": (0.55, 0.2, 0.75),
    "pink": (0.95, 0.5, 0.7), "white": (0.95, 0.95, 0.95), "black": (0.08, 0.08, 0.08),
    "gray": (0.5, 0.5, 0.5), "grey": (0.5, 0.5, 0.5), "brown": (0.5, 0.3, 0.12),
    "cyan": (0.1, 0.8, 0.85), "magenta": (0.85, 0.1, 0.75),
}
TYPE_COLORS: dict[str, str] = {
    "block": "red", "cup": "blue", "mug": "white", "bowl": "yellow", "plate": "white",
    "basket": "brown", "bottle": "green", "oven": "gray", "cabinet": "brown",
    "drawer": "brown", "knife": "gray", "fruit": "red", "button": "red", "hook": "gray",
}
FRUIT_SHAPES = ("apple", "orange", "banana")

# Object-type families used in role constraints (docs/contracts.md).
CONTAINERS = ("cup", "mug", "bowl", "basket", "bottle")
GRASPABLE = ("block", "cup", "mug", "bowl", "basket", "bottle", "knife", "fruit", "plate")
ARTICULATED = ("oven", "cabinet", "drawer")
SUPPORTS = ("plate", "bowl", "basket", "drawer", "block", "cup", "mug")
PUSHABLE = ("block", "cup", "mug", "bowl", "bottle", "fruit", "plate", "basket")
ALL_TYPES = (
    "block", "cup", "mug", "bowl", "plate", "basket", "bottle",
    "oven", "cabinet", "drawer", "knife", "fruit", "button", "hook",
)
HANDLE_TYPES = ARTICULATED + ("knife",)  # grasped at their `handle` part


def footprint_radius(type_: str, size: dict[str, float]) -> float:
    """Radius (m) of the circle around the object's centre that it covers on the table."""
    if "radius" in size:
        r = size["radius"]
        if type_ == "mug":
            r += size.get("handle", 0.0)
        return r
    if type_ == "knife":
        return size["length"] / 2
    if type_ == "hook":
        return max(0.05, size["peg_length"])
    x, y = size.get("x", 0.05), size.get("y", 0.05)
    return 0.5 * (x * x + y * y) ** 0.5


def _lab(rgb: tuple[float, float, float] | list[float]) -> tuple[float, float, float]:
    """sRGB in 0..1 → CIE Lab (D65)."""
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    x = (0.4124 * lin[0] + 0.3576 * lin[1] + 0.1805 * lin[2]) / 0.95047
    y = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    z = (0.0193 * lin[0] + 0.1192 * lin[1] + 0.9505 * lin[2]) / 1.08883

    def f(t: float) -> float:
        return t ** (1 / 3) if t > 0.008856 else 7.787 * t + 16 / 116

    fx, fy, fz = f(x), f(y), f(z)
    return 116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)


ACHROMATIC_CHROMA = 14.0  # Lab chroma below which a colour is white, gray or black (as grounding/rgbd.py)


def nearest_color_name(rgb: tuple[float, float, float] | list[float]) -> str:
    """The common colour word for an RGB colour (0..1): white/gray/black below ACHROMATIC_CHROMA by
    lightness, otherwise the named colour of the nearest hue (of those within 10° of it, the nearest in
    Lab). The scenario loader names an `[r, g, b]` object with it (ObjectSpec.color_name)."""
    import math

    L, a, b = _lab(rgb)
    names = [n for n in NAMED_COLORS if n != "grey"]
    labs = {n: _lab(NAMED_COLORS[n]) for n in names}
    if math.hypot(a, b) < ACHROMATIC_CHROMA:
        return min(("white", "gray", "black"), key=lambda n: abs(labs[n][0] - L))
    hue = math.atan2(b, a)

    def dh(n: str) -> float:
        return abs((math.atan2(labs[n][2], labs[n][1]) - hue + math.pi) % (2 * math.pi) - math.pi)

    chromatic = [n for n in names if math.hypot(labs[n][1], labs[n][2]) >= ACHROMATIC_CHROMA]
    best = min(dh(n) for n in chromatic)
    near = [n for n in chromatic if dh(n) <= best + math.radians(10)]
    return min(near, key=lambda n: math.dist(labs[n], (L, a, b)))
