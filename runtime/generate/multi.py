"""`multi`: 2-4-step tasks composed from the op templates, given as an instruction only (the planner
is in the loop); the plan is kept for the reachability check, and `success` judges the whole task.

Compositions (COMPOSITIONS, drawn uniformly): open a drawer, put something in it, close it (and press
a button after); pour, then put the cup on a plate; cut, then put the knife on a plate; pick up, then
place; push, then pick up; open, press a button, close; two places in a row.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bridgeact.runtime.generate import ranges
from bridgeact.runtime.generate.scene import Draft, path_zone
from bridgeact.runtime.generate.templates import (
    DIRECTIONS, FRONT_CAM, OPEN_START, PLACE_TOOLS, fits_in, furniture, pick, water_fits,
)


def _drawer_put_close(rng: np.random.Generator, split: str, press: bool = False) -> Draft | None:
    d = Draft(split, time_s=120.0 if press else 100.0, write_steps=False)
    dr = furniture(d, rng, "drawer", OPEN_START)
    if dr is None:
        return None
    x = d.add(rng, pick(rng, PLACE_TOOLS["drawer"]))
    if x is None or not fits_in(x, dr, fraction=0.83):
        return None
    d.steps = [{"op": "open", "target": dr.id}, {"op": "place", "tool": x.id, "target": dr.id},
               {"op": "close", "target": dr.id}]
    d.success = [{"predicate": "inside", "what": x.id, "container": dr.id},
                 {"predicate": "joint_fraction", "what": dr.id, "at_most": 0.1}]
    d.instruction = "Open the {%s}, put the {%s} in the {%s}, then close the {%s}." % (dr.id, x.id, dr.id, dr.id)
    if press:
        b = d.add(rng, "button", ranges.BUTTON_REACH)
        if b is None:
            return None
        d.steps.append({"op": "press", "target": b.id})
        d.success.append({"predicate": "pressed", "what": b.id})
        d.instruction = d.instruction[:-1] + " and press the {%s}." % b.id
    return d


def _pour_then_place(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=100.0, camera=FRONT_CAM, write_steps=False)
    tgt = d.add(rng, pick(rng, ("bowl", "basket")))
    plate = d.add(rng, "plate") if tgt is not None else None
    cup = d.add(rng, pick(rng, ("cup", "mug")), particles=int(rng.integers(25, 41))) if plate is not None else None
    if cup is None or not fits_in(cup, plate) or not water_fits(cup):
        return None
    d.steps = [{"op": "pour", "tool": cup.id, "target": tgt.id}, {"op": "place", "tool": cup.id, "target": plate.id}]
    d.success = [{"predicate": "fraction_inside", "what": f"{cup.id}.contents", "container": tgt.id, "at_least": 0.6},
                 {"predicate": "on", "what": cup.id, "support": plate.id}]
    d.instruction = "Pour the water from the {%s} into the {%s}, then put the {%s} on the {%s}." % (
        cup.id, tgt.id, cup.id, plate.id)
    return d


def _cut_then_place(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=100.0, camera=((0.2, -0.7, 0.5), (0.5, 0.0, 0.05)), write_steps=False)
    fruit = d.add(rng, "fruit")
    knife = d.add(rng, "knife") if fruit is not None else None
    plate = d.add(rng, "plate") if knife is not None else None
    if plate is None or plate.size["radius"] < 0.4 * knife.size["length"]:
        return None
    d.steps = [{"op": "cut", "tool": knife.id, "target": fruit.id},
               {"op": "place", "tool": knife.id, "target": plate.id}]
    d.success = [{"predicate": "cut", "what": fruit.id}, {"predicate": "on", "what": knife.id, "support": plate.id}]
    d.instruction = "Cut the {%s} with the {%s}, then put the {%s} on the {%s}." % (fruit.id, knife.id, knife.id,
                                                                                 plate.id)
    return d


def _pickup_then_place(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=80.0, camera=FRONT_CAM, write_steps=False)
    kind = pick(rng, ("plate", "bowl", "basket"))
    tgt = d.add(rng, kind)
    x = d.add(rng, pick(rng, PLACE_TOOLS[kind])) if tgt is not None else None
    if x is None or not fits_in(x, tgt):
        return None
    d.steps = [{"op": "pickup", "target": x.id}, {"op": "place", "tool": x.id, "target": tgt.id}]
    pred = ({"predicate": "on", "what": x.id, "support": tgt.id} if kind == "plate"
            else {"predicate": "inside", "what": x.id, "container": tgt.id})
    d.success = [pred]
    d.instruction = "Pick up the {%s}, then put the {%s} %s the {%s}." % (x.id, x.id, "on" if kind == "plate" else "in",
                                                                         tgt.id)
    return d


def _push_then_pickup(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=70.0, camera=FRONT_CAM, write_steps=False)
    x = d.add(rng, pick(rng, ("block", "cup", "fruit", "bottle")))
    if x is None:
        return None
    direction = pick(rng, tuple(DIRECTIONS))
    dist = round(float(rng.uniform(0.06, 0.1)), 3)
    ux, uy = DIRECTIONS[direction]
    if not d.is_free(x.x + ux * dist, x.y + uy * dist, x.radius, x.type, ignore=(x.id,)):
        return None
    back = x.radius + 0.05
    d.keep_free(path_zone(x.x - ux * back, x.y - uy * back, x.x + ux * dist, x.y + uy * dist), x.radius)
    d.steps = [{"op": "push", "target": x.id, "params": {"distance_m": dist, "direction": direction}},
               {"op": "pickup", "target": x.id}]
    d.success = [{"predicate": "moved", "what": x.id, "direction": direction, "min_distance_m": round(0.6 * dist, 3)},
                 {"predicate": "lifted", "what": x.id, "min_height_m": 0.1}, {"predicate": "held", "what": x.id}]
    say = {"away_from_robot": "away from you", "toward_robot": "toward you", "left": "to the left",
           "right": "to the right"}[direction]
    d.instruction = "Push the {%s} %s by %d cm, then pick up the {%s}." % (x.id, say, round(dist * 100), x.id)
    return d


def _open_press_close(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=100.0, write_steps=False)
    t = pick(rng, ("drawer", "cabinet", "oven"))
    f = furniture(d, rng, t, OPEN_START)
    b = d.add(rng, "button", ranges.BUTTON_REACH) if f is not None else None
    if b is None:
        return None
    opn = {"op": "open", "target": f.id}
    if t == "cabinet":
        opn["params"] = {"fraction": 0.6}
    d.steps = [opn, {"op": "press", "target": b.id}, {"op": "close", "target": f.id}]
    d.success = [{"predicate": "pressed", "what": b.id}, {"predicate": "joint_fraction", "what": f.id, "at_most": 0.1}]
    d.instruction = "Open the {%s}, press the {%s}, then close the {%s}." % (f.id, b.id, f.id)
    return d


def _two_places(rng: np.random.Generator, split: str) -> Draft | None:
    d = Draft(split, time_s=110.0, camera=FRONT_CAM, write_steps=False)
    kinds = [pick(rng, ("plate", "bowl", "basket")) for _ in range(2)]
    steps, success, text = [], [], []
    for kind in kinds:
        tgt = d.add(rng, kind)
        x = d.add(rng, pick(rng, PLACE_TOOLS[kind])) if tgt is not None else None
        if x is None or not fits_in(x, tgt):
            return None
        steps.append({"op": "place", "tool": x.id, "target": tgt.id})
        success.append({"predicate": "on", "what": x.id, "support": tgt.id} if kind == "plate"
                       else {"predicate": "inside", "what": x.id, "container": tgt.id})
        text.append("put the {%s} %s the {%s}" % (x.id, "on" if kind == "plate" else "in", tgt.id))
    d.steps, d.success = steps, success
    d.instruction = f"{text[0]}, then {text[1]}."
    return d


COMPOSITIONS: dict[str, Callable[[np.random.Generator, str], Draft | None]] = {
    "drawer_put_close": _drawer_put_close,
    "drawer_put_close_press": lambda rng, split: _drawer_put_close(rng, split, press=True),
    "pour_then_place": _pour_then_place, "cut_then_place": _cut_then_place,
    "pickup_then_place": _pickup_then_place, "push_then_pickup": _push_then_pickup,
    "open_press_close": _open_press_close, "two_places": _two_places,
}


COMPOSITION_TRIES = 60


def multi(rng: np.random.Generator, split: str) -> Draft | None:
    """One composition, drawn uniformly, then drawn again until its layout fits (so every composition
    is as frequent as the others, however often its layouts do not fit)."""
    name = pick(rng, tuple(COMPOSITIONS))
    for _ in range(COMPOSITION_TRIES):
        d = COMPOSITIONS[name](rng, split)
        if d is not None:
            d.distractors(rng, n_max=3)
            return d
    return None
