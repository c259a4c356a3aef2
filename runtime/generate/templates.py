"""One scene template per op: `TEMPLATES[op](rng, split) -> Draft | None` (None: this draw did not fit;
the generator draws again). Each is a pure function of the numpy Generator and the split, so it can
move into its op's module as it stands. Role fillers, start fractions and distances are listed in
docs/generator.md.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bridgeact.runtime.generate import ranges
from bridgeact.runtime.generate.scene import Draft, Obj, front_zone, path_zone

Template = Callable[[np.random.Generator, str], "Draft | None"]

# role fillers
FURNITURE = ("drawer", "cabinet", "oven")
PICKUP_TARGETS = ("block", "cup", "mug", "bowl", "basket", "bottle", "fruit", "knife")
PUSH_TARGETS = ("block", "cup", "mug", "bowl", "basket", "bottle", "fruit", "plate")
PULL_TARGETS = ("block", "cup", "mug", "bowl", "basket", "bottle", "fruit")
PLACE_TOOLS = {"plate": ("block", "cup", "mug", "fruit", "bottle"), "bowl": ("block", "fruit", "cup"),
               "basket": ("block", "cup", "mug", "fruit"), "drawer": ("block", "fruit", "cup")}
POUR_SOURCES, POUR_TARGETS = ("cup", "mug", "bowl"), ("bowl", "basket")
DIRECTIONS = {"away_from_robot": (1.0, 0.0), "toward_robot": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}
# start fractions of the joint: open from (nearly) closed, close from open
OPEN_START, CLOSE_START = (0.0, 0.15), {"drawer": (0.5, 0.95), "cabinet": (0.4, 0.8), "oven": (0.3, 0.6)}
OPEN_FRACTION = {"drawer": 0.8, "cabinet": 0.6, "oven": 0.8}  # the open step's goal; success at goal - 0.2
DRAWER_TRAVEL_MAX = 0.2
# cameras (eye, look_at) the scenes start from before the jitter
FRONT_CAM = ((1.1, 0.0, 0.7), (0.5, 0.0, 0.05))
SIDE_CAM = ((0.15, -0.8, 0.6), (0.55, 0.0, 0.1))


def pick(rng: np.random.Generator, items):
    return items[int(rng.integers(len(items)))]


def furniture(d: Draft, rng: np.random.Generator, type_: str, start: tuple[float, float]) -> Obj | None:
    o = d.add(rng, type_, ranges.FURNITURE_REACH, joint=round(float(rng.uniform(*start)), 3))
    if o is None:
        return None
    depth = {"drawer": DRAWER_TRAVEL_MAX + 0.1, "cabinet": o.size["y"] + 0.05, "oven": o.size["z"] + 0.05}[type_]
    d.keep_free(front_zone(o, depth), 0.05)
    d.camera = (SIDE_CAM[0], (0.5 * (o.x + 0.4), 0.5 * o.y, 0.12))
    return o


def travel(o: Obj) -> float:
    return min(DRAWER_TRAVEL_MAX, 0.75 * o.size["x"])


def open_(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=40.0)
    t = pick(rng, FURNITURE)
    o = furniture(d, rng, t, OPEN_START)
    if o is None:
        return None
    step = {"op": "open", "target": o.id}
    if t == "cabinet":
        step["params"] = {"fraction": OPEN_FRACTION[t]}
    d.steps = [step]
    d.success = [{"predicate": "joint_fraction", "what": o.id, "at_least": OPEN_FRACTION[t] - 0.2}]
    d.instruction = pick(rng, ("Open the {%s}." % o.id, "Please open the {%s}." % o.id))
    d.distractors(rng)
    return d


def close(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=40.0)
    t = pick(rng, FURNITURE)
    o = furniture(d, rng, t, CLOSE_START[t])
    if o is None:
        return None
    d.steps = [{"op": "close", "target": o.id}]
    d.success = [{"predicate": "joint_fraction", "what": o.id, "at_most": 0.1}]
    d.instruction = pick(rng, ("Close the {%s}." % o.id, "Shut the {%s}." % o.id))
    d.distractors(rng)
    return d


def pickup(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=30.0, camera=FRONT_CAM)
    o = d.add(rng, pick(rng, PICKUP_TARGETS))
    if o is None:
        return None
    d.steps = [{"op": "pickup", "target": o.id}]
    d.success = [{"predicate": "lifted", "what": o.id, "min_height_m": 0.1}, {"predicate": "held", "what": o.id}]
    d.instruction = pick(rng, ("Pick up the {%s}." % o.id, "Lift the {%s}." % o.id))
    d.distractors(rng)
    return d


def place(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=60.0, camera=FRONT_CAM)
    kind = pick(rng, tuple(PLACE_TOOLS))
    if kind == "drawer":
        tgt = furniture(d, rng, "drawer", (0.9, 1.0))
    else:
        tgt = d.add(rng, kind)
    if tgt is None:
        return None
    tool = d.add(rng, pick(rng, PLACE_TOOLS[kind]))
    if tool is None or not fits_in(tool, tgt):
        return None
    d.steps = [{"op": "place", "tool": tool.id, "target": tgt.id}]
    pred = "on" if kind == "plate" else "inside"
    d.success = [{"predicate": pred, "what": tool.id, ("support" if pred == "on" else "container"): tgt.id}]
    word = "on" if kind == "plate" else "in"
    d.instruction = pick(rng, ("Put the {%s} %s the {%s}." % (tool.id, word, tgt.id),
                               "Place the {%s} %s the {%s}." % (tool.id, word, tgt.id)))
    d.distractors(rng)
    return d


WATER_HEAP = 1.6  # particles up to this many times what stacks to the rim (the shipped cup holds 40 for 24)
WATER_MIN = 12


def water_fits(o: Obj) -> bool:
    """Trim the drawn water to what the container holds (WATER_HEAP × its rim capacity); False when that
    leaves fewer than WATER_MIN particles."""
    from bridgeact.runtime.generate.geometry import particle_capacity

    cap = int(WATER_HEAP * particle_capacity(o.type, o.size))
    if o.particles is None or cap < WATER_MIN:
        return False
    o.particles = min(o.particles, cap)
    return True


def inner_half_width(o: Obj, fraction: float | None = None) -> float:
    """The free half width inside a place target (m); a drawer's at its joint fraction (its start if None)."""
    s = o.size
    if o.type == "plate":
        return s["radius"]
    if o.type == "bowl":
        return s["radius"] - s["wall"]
    if o.type == "basket":
        return min(s["x"], s["y"]) / 2 - s["wall"]
    if o.type == "drawer":
        f = o.joint if fraction is None else fraction
        return min(o.size["y"] / 2 - 0.03, travel(o) * (f or 0.0) / 2 - 0.01)
    return 0.0


def fits_in(tool: Obj, target: Obj, fraction: float | None = None) -> bool:
    """The tool's footprint fits inside the target with 1 cm to spare (a drawer open at `fraction`)."""
    r = tool.radius if tool.type != "mug" else tool.size["radius"] + 0.5 * tool.size["handle"]
    if tool.type == "fruit" and tool.shape == "banana":
        r = 2.2 * tool.size["radius"]
    return r + 0.01 <= inner_half_width(target, fraction)


def push(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=30.0, camera=FRONT_CAM)
    o = d.add(rng, pick(rng, PUSH_TARGETS))
    if o is None:
        return None
    direction = pick(rng, tuple(DIRECTIONS))
    dist = round(float(rng.uniform(0.06, 0.12)), 3)
    ux, uy = DIRECTIONS[direction]
    x1, y1 = o.x + ux * dist, o.y + uy * dist
    if not d.is_free(x1, y1, o.radius, o.type, ignore=(o.id,)):
        return None
    back = o.radius + 0.05  # the fingers start behind it
    d.keep_free(path_zone(o.x - ux * back, o.y - uy * back, x1, y1), o.radius)
    d.steps = [{"op": "push", "target": o.id, "params": {"distance_m": dist, "direction": direction}}]
    d.success = [{"predicate": "moved", "what": o.id, "direction": direction, "min_distance_m": round(0.6 * dist, 3)}]
    say = {"away_from_robot": "away from you", "toward_robot": "toward you", "left": "to the left",
           "right": "to the right"}[direction]
    d.instruction = "Push the {%s} %s by %d cm." % (o.id, say, round(dist * 100))
    d.distractors(rng)
    return d


def pull(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=40.0, camera=FRONT_CAM)
    if rng.random() < 0.35:
        o = furniture(d, rng, "drawer", OPEN_START)
        if o is None:
            return None
        dist = round(float(rng.uniform(0.08, 0.9 * travel(o))), 3)
        lo = (o.joint or 0.0) + 0.6 * dist / travel(o)
        d.success = [{"predicate": "joint_fraction", "what": o.id, "at_least": round(min(lo, 0.95), 3)}]
    else:
        o = d.add(rng, pick(rng, PULL_TARGETS))
        if o is None:
            return None
        dist = round(float(rng.uniform(0.06, 0.12)), 3)
        if not d.is_free(o.x - dist, o.y, o.radius, o.type, ignore=(o.id,)):
            return None
        d.keep_free(path_zone(o.x, o.y, o.x - dist, o.y), o.radius)
        d.success = [{"predicate": "moved", "what": o.id, "direction": "toward_robot",
                      "min_distance_m": round(0.6 * dist, 3)}]
    d.steps = [{"op": "pull", "target": o.id, "params": {"distance_m": dist}}]
    d.instruction = "Pull the {%s} toward you by %d cm." % (o.id, round(dist * 100))
    d.distractors(rng)
    return d


def pour(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=60.0, camera=FRONT_CAM)
    src_t = pick(rng, POUR_SOURCES)
    tgt_t = "basket" if src_t == "bowl" else pick(rng, POUR_TARGETS)
    tgt = d.add(rng, tgt_t)
    if tgt is None:
        return None
    src = d.add(rng, src_t, particles=int(rng.integers(25, 41)))
    if src is None or not water_fits(src):
        return None
    d.steps = [{"op": "pour", "tool": src.id, "target": tgt.id}]
    d.success = [{"predicate": "fraction_inside", "what": f"{src.id}.contents", "container": tgt.id,
                  "at_least": 0.6}]
    d.instruction = pick(rng, ("Pour the water from the {%s} into the {%s}." % (src.id, tgt.id),
                               "Pour the {%s} into the {%s}." % (src.id, tgt.id)))
    d.distractors(rng)
    return d


def press(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=20.0, camera=FRONT_CAM)
    o = d.add(rng, "button", ranges.BUTTON_REACH)
    if o is None:
        return None
    if rng.random() < 0.3:
        d.add(rng, "button", ranges.BUTTON_REACH)  # a second button in another colour
    d.steps = [{"op": "press", "target": o.id}]
    d.success = [{"predicate": "pressed", "what": o.id}]
    d.instruction = pick(rng, ("Press the {%s}." % o.id, "Push down the {%s}." % o.id))
    d.distractors(rng)
    return d


def hang_on(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=60.0, camera=((0.2, -0.8, 0.6), (0.55, 0.0, 0.15)))
    hook = d.add(rng, "hook", ranges.HOOK_REACH)
    if hook is None:
        return None
    L = hook.size["peg_length"]
    from bridgeact.runtime.generate.scene import local_to_world

    d.keep_free([local_to_world(hook, -0.0125 - L * k / 3, 0.0) for k in range(1, 5)], 0.09)
    mug = d.add(rng, "mug")
    if mug is None:
        return None
    d.steps = [{"op": "hang_on", "tool": mug.id, "target": hook.id}]
    d.success = [{"predicate": "hung", "what": mug.id, "on": hook.id}]
    d.instruction = "Hang the {%s} on the {%s}." % (mug.id, hook.id)
    d.distractors(rng)
    return d


def cut(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=60.0, camera=((0.2, -0.7, 0.5), (0.5, 0.0, 0.05)))
    fruit = d.add(rng, "fruit")
    if fruit is None:
        return None
    knife = d.add(rng, "knife")
    if knife is None:
        return None
    d.steps = [{"op": "cut", "tool": knife.id, "target": fruit.id}]
    d.success = [{"predicate": "cut", "what": fruit.id}]
    d.instruction = pick(rng, ("Cut the {%s}." % fruit.id, "Cut the {%s} with the {%s}." % (fruit.id, knife.id)))
    d.distractors(rng)
    return d


TEMPLATES: dict[str, Template] = {"open": open_, "close": close, "pickup": pickup, "place": place, "push": push,
                                  "pull": pull, "pour": pour, "press": press, "hang_on": hang_on, "cut": cut}
