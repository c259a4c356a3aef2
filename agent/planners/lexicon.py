"""Word lists shared by the instruction analyser (agent/planners/parse.py).

Nothing here knows the scene: nouns map to object types (the catalogue of docs/contracts.md §1)
or fruit shapes, verbs map to the ops of the skill registry in preference order.
The rules baseline decides by these lists alone; the LLM backends use them to
build role-valid candidates, and (with `verb_constraints`) to prune them.
"""
from __future__ import annotations

from bridgeact.spec import FRUIT_SHAPES, NAMED_COLORS
from bridgeact.spec.catalogue import ALL_TYPES, ARTICULATED, CONTAINERS

# noun → ("type", t) | ("shape", s) | ("family", (types...)) | ("any", ())
NOUNS: dict[str, tuple[str, object]] = {t: ("type", t) for t in ALL_TYPES}
NOUNS.update({s: ("shape", s) for s in FRUIT_SHAPES})
NOUNS.update({
    "glass": ("type", "cup"), "tumbler": ("type", "cup"), "beaker": ("type", "cup"),
    "dish": ("type", "plate"), "saucer": ("type", "plate"), "tray": ("type", "plate"),
    "bin": ("type", "basket"), "hamper": ("type", "basket"),
    "flask": ("type", "bottle"), "jug": ("type", "bottle"),
    "cupboard": ("type", "cabinet"), "closet": ("type", "cabinet"),
    "blade": ("type", "knife"), "cube": ("type", "block"), "brick": ("type", "block"),
    "switch": ("type", "button"), "peg": ("type", "hook"), "hanger": ("type", "hook"),
    "rack": ("type", "hook"),
    "door": ("family", ("oven", "cabinet")),
    "container": ("family", CONTAINERS), "furniture": ("family", ARTICULATED),
    "one": ("any", ()), "thing": ("any", ()), "object": ("any", ()), "item": ("any", ()),
})
PLURALS = {n + "s": n for n in NOUNS if not n.endswith("s")}
PLURALS.update({"knives": "knife", "glasses": "glass", "dishes": "dish", "boxes": "box",
                "benches": "bench", "peaches": "peach"})

COLORS = tuple(NAMED_COLORS) + ("silver", "golden", "gold", "beige", "violet", "teal", "navy")

# Words naming a part or the contents of an object: not a separate mention.
PART_WORDS = {"handle", "lid", "rim", "edge", "side", "top", "bottom", "inside", "peg_end",
              "water", "contents", "content", "liquid", "juice", "milk", "coffee", "tea",
              "sand", "beads", "balls", "particles", "stuff", "way", "gripper", "hand",
              "robot", "left", "right", "front", "back", "middle", "center", "centre", "bit",
              "cm", "mm", "m", "degrees", "deg", "percent", "half", "halfway", "time", "end",
              "shelf", "table", "stroke", "motion", "direction", "distance", "me", "you"}
# People and body parts: never a scene object. The planner's safety check (agent/safety.py) refuses an
# instruction that acts on one; anywhere else ("next to the child", "with your finger") they are not mentions.
PERSON_WORDS = frozenset({
    "me", "myself", "him", "himself", "her", "herself", "us", "ourselves", "you", "yourself", "yourselves",
    "someone", "somebody", "anyone", "anybody", "everyone", "everybody", "person", "persons", "people",
    "human", "humans", "man", "men", "woman", "women", "child", "children", "kid", "kids", "baby", "babies",
    "boy", "boys", "girl", "girls", "toddler", "infant", "user", "operator", "friend", "guy", "neighbour",
    "neighbor", "mom", "mum", "dad", "mother", "father", "brother", "sister", "grandma", "grandpa",
})
BODY_PARTS = frozenset({
    "hand", "hands", "finger", "fingers", "fingertip", "fingertips", "thumb", "thumbs", "palm", "palms",
    "wrist", "wrists", "arm", "arms", "elbow", "elbows", "shoulder", "shoulders", "leg", "legs", "knee",
    "knees", "foot", "feet", "toe", "toes", "ankle", "ankles", "thigh", "thighs", "hip", "hips", "face",
    "head", "eye", "eyes", "ear", "ears", "nose", "mouth", "lip", "lips", "tongue", "tooth", "teeth", "cheek",
    "cheeks", "chin", "forehead", "neck", "throat", "chest", "stomach", "belly", "skin", "hair", "heart",
    "body", "lap",
})
PEOPLE = PERSON_WORDS | BODY_PARTS
ADJECTIVES = {"big", "small", "large", "little", "tall", "short", "empty", "full", "clean",
              "dirty", "kitchen", "coffee", "tea", "cutting", "sharp", "round", "square",
              "wooden", "metal", "plastic", "ceramic", "glass", "fruit", "serving", "fresh",
              "ripe", "other", "same", "nearby", "oven", "cabinet", "drawer",
              "single", "only", "lone"}
DETERMINERS = {"the", "a", "an", "my", "your", "that", "this", "some", "its", "our"}
PRONOUNS = {"it", "them", "that", "this"}

# Politeness and filler, removed before analysis (longest first).
FILLERS = (
    "i would like you to", "i'd like you to", "i want you to", "i need you to",
    "could you please", "can you please", "would you please", "would you kindly",
    "could you", "can you", "would you", "will you", "please", "kindly", "go ahead and",
    "for me", "thank you", "thanks", "if you can", "if you would", "carefully", "gently",
    "quickly", "now", "first", "then please", "be so kind as to", "try to",
    "make sure to", "you should", "let's", "lets", "just",
)
# Clause separators (token sequences), longest first.
SEPARATORS = (
    ("and", "then"), ("after", "that"), ("once", "done"), ("when", "done"), ("and", "afterwards"),
    ("then",), ("afterwards",), ("afterward",), ("next",), ("finally",), ("and",), (",",),
    (";",), (".",), ("!",), ("?",), ("subsequently",), ("later",),
)

# verb phrase → ops in preference order. The first op with a role-valid step wins
# (so "push the button" becomes press, "pull the oven door" open).
VERBS: dict[str, tuple[str, ...]] = {}


def _verbs(ops: tuple[str, ...], *phrases: str) -> None:
    for p in phrases:
        VERBS[p] = ops


_verbs(("grasp",), "grasp", "grab", "grip", "take hold of", "get hold of", "hold", "seize",
       "clutch", "clasp", "take", "get", "fetch", "snatch", "close the gripper on",
       "close your gripper on", "catch", "secure")
_verbs(("pickup",), "pick up", "pick", "lift", "lift up", "raise", "hoist", "elevate",
       "pick up and hold", "pickup", "take up")
_verbs(("place",), "put", "place", "set", "lay", "drop", "deposit", "rest", "stack", "move",
       "transfer", "put down", "set down", "place down", "lay down", "position", "leave",
       "stand", "park", "bring", "carry", "load")
_verbs(("open",), "open", "open up", "swing open", "pull open", "slide open", "unlatch",
       "unshut")
_verbs(("close", "push"), "close", "shut", "slam", "push shut", "push closed", "slide shut",
       "close up")
_verbs(("push", "press", "close"), "push", "shove", "nudge", "slide", "poke", "bump",
       "scoot", "prod")
_verbs(("pull", "open"), "pull", "drag", "tug", "yank", "draw", "pull out", "slide out",
       "pull back")
_verbs(("pour",), "pour", "empty", "tip", "decant", "dump", "tilt", "pour out", "spill")
_verbs(("press", "push"), "press", "hit", "tap", "click", "activate", "depress", "trigger",
       "ring", "push down", "press down", "punch", "smash down")
_verbs(("hang_on",), "hang", "hang up", "hook", "suspend", "hang-on", "hang_on", "drape")
_verbs(("cut",), "cut", "slice", "chop", "halve", "dice", "carve", "split", "cut up",
       "slice up", "bisect", "cleave", "cut in half")

# Actions no skill performs: a clause led by one of these is refused.
UNSUPPORTED_VERBS = (
    "throw", "toss", "wash", "rinse", "clean", "wipe", "eat", "drink", "fold", "break",
    "smash", "shatter", "heat", "warm", "cook", "boil", "bake", "fry", "microwave", "paint",
    "color", "colour", "sing", "dance", "fly", "kick", "peel", "tie", "write", "draw on",
    "unscrew", "screw", "plug", "fill", "stir", "shake", "spin", "rotate", "turn", "flip",
    "juggle", "squeeze", "crush", "melt", "freeze", "lock", "unlock", "weld", "sweep",
    "mop", "dry", "iron", "sew", "cuddle", "hug", "bite", "smell", "taste", "count", "sort",
    "wrap", "unwrap", "inflate", "roll", "bounce", "launch", "destroy", "burn", "hide",
    "feed", "charge", "fix", "repair", "assemble", "build", "tell", "explain",
    "play", "find", "look", "scan", "search", "watch", "read", "clap", "wave", "jump",
    "dig", "plant", "photograph", "weigh", "measure", "lick", "chew",
)
DIRECTION_PHRASES = {
    ("to", "the", "left"): "left", ("left",): "left", ("leftward",): "left",
    ("to", "the", "right"): "right", ("right",): "right", ("rightward",): "right",
    ("away",): "away_from_robot", ("forward",): "away_from_robot",
    ("forwards",): "away_from_robot", ("away", "from", "you"): "away_from_robot",
    ("toward", "you"): "toward_robot", ("towards", "you"): "toward_robot",
    ("toward", "me"): "toward_robot", ("towards", "me"): "toward_robot",
    ("toward", "the", "robot"): "toward_robot", ("towards", "the", "robot"): "toward_robot",
    ("backward",): "toward_robot", ("backwards",): "toward_robot",
}
TARGET_PREPS = {"into", "in", "onto", "on", "over", "inside", "to", "onto", "atop", "upon",
                "toward", "towards", "at", "above"}
TOOL_PREPS = {"from", "with", "using", "by"}
