"""Instruction analysis shared by every local planner.

instruction → clauses (split on then/and/afterwards/;/,) → per clause: the verb
(lexicon), the object mentions (colour/type/shape words or ids, resolved against
the scene), pronouns ("it") resolved to the held object or the last step's focus,
and explicit parameters ("10 cm to the left"). `candidates` enumerates the
role-valid steps a clause can mean; a backend chooses one per clause.

Refusals (`PlanRefusal`) are raised here for objects the scene lacks, ambiguous
references and actions no skill performs.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

from bridgeact.agent.plan import PlanRefusal
from bridgeact.agent.planners import lexicon as L
from bridgeact.spec import ObjectSpec, Step
from bridgeact.skills.registry import OPS, op_spec

_TOKEN = re.compile(r"\d+(?:\.\d+)?|[a-z][a-z0-9_\-']*|[,;.!?%°]")


def tokenize(text: str) -> list[str]:
    toks = _TOKEN.findall(text.lower().replace("’", "'"))
    return [t.rstrip("'").replace("'s", "") if t.endswith("'s") else t for t in toks]


def _match(tokens: Sequence[str], i: int, phrase: Sequence[str]) -> bool:
    return tuple(tokens[i:i + len(phrase)]) == tuple(phrase)


def strip_fillers(tokens: list[str]) -> list[str]:
    fillers = sorted((tuple(f.split()) for f in L.FILLERS), key=len, reverse=True)
    out, i = [], 0
    while i < len(tokens):
        f = next((f for f in fillers if _match(tokens, i, f)), None)
        if f is not None:
            i += len(f)
            continue
        out.append(tokens[i])
        i += 1
    return out


@dataclass
class Mention:
    index: int  # token index of the head noun (or pronoun)
    text: str  # the words as written ("red cup", "it")
    oid: str | None = None  # resolved scene id; None for unresolved pronouns
    role_hint: str | None = None  # "tool" | "target" | None (from the preposition)
    pronoun: bool = False
    implicit: bool = False  # filled in (held object, the only knife, …), not written


@dataclass
class Clause:
    tokens: list[str]
    verb: str | None = None  # the verb phrase found ("pick up")
    verb_index: int = -1
    ops: tuple[str, ...] = ()  # ops the verb may mean, in preference order
    unsupported: str | None = None  # an action no skill performs
    mentions: list[Mention] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def text(self) -> str:
        return " ".join(self.tokens)

    @property
    def ids(self) -> list[str]:
        return [m.oid for m in self.mentions if m.oid is not None]


def _find_verb(tokens: list[str]) -> tuple[str | None, int, int, bool]:
    """(phrase, index, length, supported) of the first verb not used as a noun."""
    phrases = [(tuple(p.split()), True) for p in L.VERBS]
    phrases += [(tuple(p.split()), False) for p in L.UNSUPPORTED_VERBS]
    phrases.sort(key=lambda x: len(x[0]), reverse=True)
    for i in range(len(tokens)):
        if i > 0 and (tokens[i - 1] in L.DETERMINERS or tokens[i - 1] in L.COLORS):
            continue
        for p, ok in phrases:
            if _match(tokens, i, p):
                return " ".join(p), i, len(p), ok
    return None, -1, 0, False


def split_clauses(tokens: list[str]) -> list[list[str]]:
    seps = sorted(L.SEPARATORS, key=len, reverse=True)
    parts: list[list[str]] = [[]]
    joiners: list[tuple[str, ...]] = []
    i = 0
    while i < len(tokens):
        s = next((s for s in seps if _match(tokens, i, s)), None)
        if s is not None:
            parts.append([])
            joiners.append(s)
            i += len(s)
            continue
        parts[-1].append(tokens[i])
        i += 1
    out: list[list[str]] = []
    for k, p in enumerate(parts):
        if not p:
            continue
        weak = k > 0 and joiners[k - 1] in (("and",), (",",))
        starts_np = p[0] in L.DETERMINERS or p[0] in L.COLORS or p[0] in L.NOUNS
        if out and weak and starts_np and _find_verb(p)[0] is None:
            out[-1].extend(["and"] + p)  # "the cup and the bowl": not a new clause
        else:
            out.append(p)
    return out


def _noun_at(tokens: list[str], i: int) -> str | None:
    t = tokens[i]
    t = L.PLURALS.get(t, t)
    if t == "orange" and i + 1 < len(tokens) and L.PLURALS.get(tokens[i + 1], tokens[i + 1]) in L.NOUNS:
        return None  # colour: "the orange cup"
    return t if t in L.NOUNS else None


def _resolve(noun: str, colors: list[str], objects: Sequence[ObjectSpec], text: str) -> str:
    kind, val = L.NOUNS[noun]
    if kind == "type":
        pool = [o for o in objects if o.type == val]
    elif kind == "shape":
        pool = [o for o in objects if o.type == "fruit" and (o.shape == val or o.id == val)]
    elif kind == "family":
        pool = [o for o in objects if o.type in val]  # type: ignore[operator]
    else:
        pool = list(objects)
    named = [o for o in pool if colors and (o.color_name or "").lower() in colors]
    if colors:
        pool = named
    if not pool:
        have = ", ".join(o.id for o in objects) or "nothing"
        raise PlanRefusal(f"the scene has no {text} (it has: {have}).")
    if len(pool) > 1:
        exact = [o for o in pool if o.id == "_".join(colors + [noun]) or o.id == noun]
        if len(exact) == 1:
            return exact[0].id
        raise PlanRefusal(f"`{text}` is ambiguous: it could be {' or '.join(o.id for o in pool)}.")
    return pool[0].id


def _colors_before(tokens: list[str], i: int) -> list[str]:
    k, colors = i - 1, []
    while k >= 0 and (tokens[k] in L.COLORS or tokens[k] in L.ADJECTIVES):
        if tokens[k] in L.COLORS:
            colors.insert(0, tokens[k])
        k -= 1
    return colors


def find_mentions(tokens: list[str], skip: set[int], objects: Sequence[ObjectSpec]) -> list[Mention]:
    ids = {o.id for o in objects}
    out: list[Mention] = []
    for i, t in enumerate(tokens):
        if i in skip:
            continue
        hint = None
        j = i - 1
        while j >= 0 and (tokens[j] in L.DETERMINERS or tokens[j] in L.COLORS or tokens[j] in L.ADJECTIVES
                          or tokens[j] in ("of", "top")):
            j -= 1
        if j >= 0 and tokens[j] in L.TARGET_PREPS:
            hint = "target"
        elif j >= 0 and tokens[j] in L.TOOL_PREPS:
            hint = "tool"
        if t in ids:
            colors = _colors_before(tokens, i)
            obj = next(o for o in objects if o.id == t)
            if not colors or (obj.color_name or "").lower() in colors:
                out.append(Mention(i, t, t, hint))
                continue
            if not any(o.type == obj.type and (o.color_name or "").lower() in colors for o in objects):
                text = " ".join(colors + [t])
                raise PlanRefusal(f"the scene has no {text} (`{t}` is {obj.color_name}).")
            # another object of the id's type has the colour ("the red mug" where `mug` is the pink one and
            # `mug_2` the red): resolved by type and colour among all objects, below
        if t in L.PRONOUNS:
            nxt = tokens[i + 1] if i + 1 < len(tokens) else None
            if t in ("that", "this") and nxt is not None and (nxt in L.NOUNS or nxt in L.COLORS
                                                               or nxt in L.ADJECTIVES):
                continue
            out.append(Mention(i, t, None, hint, pronoun=True))
            continue
        noun = _noun_at(tokens, i)
        prev_noun = i > 0 and _noun_at(tokens, i - 1) is not None and (i - 1) not in skip
        if noun is None or (noun == "door" and prev_noun):
            if (i > 0 and tokens[i - 1] in L.DETERMINERS and t not in L.PART_WORDS and t not in L.PEOPLE
                    and t not in L.ADJECTIVES and t not in L.COLORS and not t[0].isdigit()
                    and t not in L.VERBS and (i + 1 >= len(tokens) or _noun_at(tokens, i + 1) is None)):
                raise PlanRefusal(f"the scene has no `{t}` (it has: {', '.join(sorted(ids)) or 'nothing'}).")
            continue
        if i + 1 < len(tokens) and _noun_at(tokens, i + 1) is not None and tokens[i + 1] != "door":
            continue  # compound: "fruit bowl" → the head noun is the next word
        colors = _colors_before(tokens, i)
        text = " ".join(colors + [L.PLURALS.get(t, t)])
        oid = _resolve(noun, colors, objects, text)
        if out and out[-1].oid == oid and out[-1].index == i - 1:
            continue
        out.append(Mention(i, text, oid, hint))
    return out


def _params(tokens: list[str]) -> dict[str, Any]:
    p: dict[str, Any] = {}
    units = {"cm": 0.01, "centimeter": 0.01, "centimeters": 0.01, "centimetres": 0.01,
             "mm": 0.001, "millimeters": 0.001, "m": 1.0, "meter": 1.0, "meters": 1.0,
             "metres": 1.0, "inch": 0.0254, "inches": 0.0254}
    for i, t in enumerate(tokens[:-1]):
        if re.fullmatch(r"\d+(?:\.\d+)?", t):
            u = tokens[i + 1]
            if u in units:
                p["distance"] = round(float(t) * units[u], 4)
            elif u in ("degrees", "degree", "deg", "°"):
                p["angle"] = float(t)
            elif u in ("%", "percent"):
                p["fraction"] = float(t) / 100.0
    for phrase, d in sorted(L.DIRECTION_PHRASES.items(), key=lambda x: -len(x[0])):
        if any(_match(tokens, i, phrase) for i in range(len(tokens))):
            p["direction"] = d
            break
    if "halfway" in tokens or _match_any(tokens, ("half", "way")):
        p["fraction"] = 0.5
    elif "fully" in tokens or "completely" in tokens or _match_any(tokens, ("all", "the", "way")):
        p.setdefault("fraction", 1.0)
    return p


def _match_any(tokens: Sequence[str], phrase: Sequence[str]) -> bool:
    return any(_match(tokens, i, phrase) for i in range(len(tokens)))


def analyse_clause(tokens: list[str], objects: Sequence[ObjectSpec]) -> Clause:
    verb, vi, vlen, ok = _find_verb(tokens)
    c = Clause(tokens=tokens, verb=verb, verb_index=vi, params=_params(tokens))
    if verb is not None and not ok:
        c.unsupported = verb
    elif verb is not None:
        c.ops = L.VERBS[verb]
        rest = tokens[vi + vlen:]
        if "push" in c.ops or "pull" in c.ops:
            if "open" in rest:
                c.ops = ("open",)
            elif "shut" in rest or "closed" in rest:
                c.ops = ("close",)
        if c.ops[0] == "place" and "direction" in c.params:
            c.ops = ("push", "place")
        if c.ops[0] == "place":
            c.ops = ("place", "hang_on")
    skip = set(range(vi, vi + vlen)) if verb is not None else set()
    c.mentions = find_mentions(tokens, skip, objects)
    return c


def analyse(instruction: str, objects: Sequence[ObjectSpec]) -> list[Clause]:
    """All clauses with their verbs and resolved (non-pronoun) mentions."""
    tokens = strip_fillers(tokenize(instruction))
    clauses = [analyse_clause(t, objects) for t in split_clauses(tokens)]
    clauses = [c for c in clauses if c.verb is not None or c.mentions]
    if not clauses:
        raise PlanRefusal(f"no operation found in {instruction!r}; the robot can: {', '.join(OPS)}.")
    return clauses


# --- pronouns and candidates ---------------------------------------------------
def focus(step: Step) -> str:
    """The object a step is 'about' (what a following "it" refers to)."""
    return step.tool if step.tool is not None else step.target


def resolve_pronouns(c: Clause, held: str | None, last: Step | None) -> None:
    for m in c.mentions:
        if m.pronoun and m.oid is None:
            ref = held or (focus(last) if last is not None else None)
            if ref is None:
                raise PlanRefusal(f"`{m.text}` does not refer to anything yet.")
            m.oid = ref


def _valid(op: str, target: str, tool: str | None, by_id: dict[str, ObjectSpec]) -> bool:
    spec = op_spec(op)
    if by_id[target].type not in spec.target_types:
        return False
    if spec.needs_tool:
        return tool is not None and tool != target and by_id[tool].type in spec.tool_types
    return tool is None


def _only(types: Iterable[str], exclude: str, objects: Sequence[ObjectSpec]) -> str | None:
    pool = [o.id for o in objects if o.type in tuple(types) and o.id != exclude]
    return pool[0] if len(pool) == 1 else None


def candidates(c: Clause, objects: Sequence[ObjectSpec], held: str | None,
               ops: Iterable[str] = OPS) -> list[Step]:
    """Role-valid steps over the clause's mentions (+ held object, + the only fitting tool)."""
    by_id = {o.id: o for o in objects}
    ids = list(dict.fromkeys(c.ids))
    out: list[Step] = []
    for op in ops:
        spec = op_spec(op)
        if op == "grasp" and not ids:
            continue
        if not spec.needs_tool:
            out += [Step(op, t) for t in ids if _valid(op, t, None, by_id)]
            continue
        pairs = [(a, b) for a in ids for b in ids if a != b]
        if len(ids) == 1:
            (m,) = ids
            if held is not None and held != m:
                pairs.append((held, m))
            tool = _only(spec.tool_types, m, objects)
            if tool is not None:
                pairs.append((tool, m))
            if op != "place":
                target = _only(spec.target_types, m, objects)
                if target is not None:
                    pairs.append((m, target))
        elif not ids and held is not None:
            target = _only(spec.target_types, held, objects) if op != "place" else None
            if target is not None:
                pairs.append((held, target))
        out += [Step(op, b, a) for a, b in dict.fromkeys(pairs) if _valid(op, b, a, by_id)]
    return list({(s.op, s.target, s.tool): s for s in out}.values())


def attach_params(step: Step, c: Clause) -> Step:
    key = {"push": {"distance": "distance_m", "direction": "direction"},
           "pull": {"distance": "distance_m"}, "pickup": {"distance": "height_m"},
           "pour": {"angle": "angle_deg"}, "open": {"fraction": "fraction"},
           "close": {"fraction": "fraction"}}.get(step.op, {})
    params = {key[k]: v for k, v in c.params.items() if k in key}
    if step.op == "close" and params.get("fraction") == 1.0:
        params.pop("fraction")
    return Step(step.op, step.target, step.tool, step.region, params)


def role_score(step: Step, c: Clause) -> int:
    """How well a step's roles agree with the prepositions ("into the bowl" → target)."""
    score = 0
    for m in c.mentions:
        if m.oid is None:
            continue
        role = "tool" if step.tool == m.oid else "target" if step.target == m.oid else None
        want = m.role_hint or ("target" if (step.op == "cut" or step.tool is None) else "tool")
        score += 1 if role == want else 0
    return score
