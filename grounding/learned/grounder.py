"""`learned` grounder: a phrase → object (and part) regions from one RGB-D frame, with a trained model.

Candidate segments (segments.py) → the grounding network (model.py) scores which segments the
phrase names and which belong together → named segments (p > `threshold`) are grouped into object
instances by the pair head (segments with p > `threshold / 2` that belong with a named one join
it) → the best instance is the region; every instance is reported in `info["candidates"]`
(score, points, centroid), so the verifier can tell "not found" (no instance) from "ambiguous"
(two). A part ("handle", "drawer front" …) is the object's points whose part-head class is that part;
fewer than `min_points` of them → the whole object with `recovered=True`.

A relational phrase ("the red cup on the left", "the mug next to the plate") is split by
relations.py: the model grounds the description alone (its relation term left out) and the relation
picks the extreme candidate by geometry. Each candidate carries `type_score` (the model's score for
"the <type>" alone) and `colour_de` (the phrase colour's ΔE to it), and `info["lookalikes"]` lists
objects outside the candidates that look like the type — what the verifier checks (grounding/verify.py).

Reads the camera only (rgb, depth, K, T_world_cam, self_mask) — never seg or labels.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bridgeact.grounding.base import Grounder, GroundingError, Observation, Region
from bridgeact.grounding.learned.features import colour_query, point_features, segment_features
from bridgeact.grounding.learned.relations import RelationalPhrase, RelationConfig, parse_relation, resolve
from bridgeact.grounding.learned.segments import SegmentConfig, Segments, segment
from bridgeact.grounding.learned.model import LAB_W
from bridgeact.grounding.lexicon import PARTS, canonical_part, parse_phrase, srgb_to_lab
from bridgeact.spec import FRUIT_SHAPES, TYPE_SIZES


TYPE_WORDS = tuple(TYPE_SIZES) + tuple(FRUIT_SHAPES)


def type_word(text: str) -> str | None:
    """The last catalogue type or fruit word of `text` ("the mug with a handle" → mug), or None."""
    words = [w for w in text.lower().split() if w in TYPE_WORDS]
    return words[-1] if words else None


def _groups(named: np.ndarray, same: np.ndarray) -> list[list[int]]:
    """Connected groups of the `named` segments ((S,) bool) under `same` ((S, S) bool)."""
    idx = list(np.flatnonzero(named))
    parent = {i: i for i in idx}

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a in idx:
        for b in idx:
            if a < b and same[a, b] and same[b, a]:
                parent[root(a)] = root(b)
    out: dict[int, list[int]] = {}
    for i in idx:
        out.setdefault(root(i), []).append(i)
    return list(out.values())


class LearnedGrounder(Grounder):
    name = "learned"

    def __init__(self, weights: str = "", threshold: float = 0.5, min_points: int = 15, n_points: int = 32,
                 net: Any = None, seg_cfg: SegmentConfig | None = None, text_encoder: Any = None,
                 relations: bool = True, relation_cfg: RelationConfig | None = None,
                 lookalike_score: float = 0.05, relation_lookalike: tuple[float, float] = (0.1, 10.0)) -> None:
        if not 0 < threshold < 1:
            raise ValueError(f"`threshold` must be in (0, 1), got {threshold}")
        if not 0 < lookalike_score <= relation_lookalike[0] <= 1 or relation_lookalike[1] < 0:
            raise ValueError(f"`lookalike_score` must be in (0, `relation_lookalike[0]`] <= 1 and `relation_lookalike[1]` "
                             f">= 0, got {lookalike_score}, {relation_lookalike}")
        if net is None:
            from bridgeact.grounding.learned.weights import DEFAULT_WEIGHTS, load_checkpoint

            path = Path(weights) if weights else DEFAULT_WEIGHTS
            if not path.is_file():
                raise GroundingError(f"the learned grounder's weights are missing: {path}")
            net, seg_cfg, enc_name, self.record = load_checkpoint(path)
            from bridgeact.grounding.text import phrase_encoder

            text_encoder = phrase_encoder(enc_name, dim=net.cfg.text_dim)
        if text_encoder is None:
            raise ValueError("`text_encoder` is needed with a given `net`")
        self.net, self.seg_cfg, self.enc = net.eval(), seg_cfg or SegmentConfig(), text_encoder
        self.threshold, self.min_points, self.n_points = threshold, min_points, n_points
        self.relations, self.relation_cfg = relations, relation_cfg or RelationConfig()
        self.lookalike_score, self.relation_lookalike = lookalike_score, relation_lookalike

    def ground(self, obs: Observation, object_id: str, text: str, part: str | None = None) -> Region:
        if not isinstance(text, str) or not text.strip():
            raise GroundingError("the phrase is empty: nothing to look for")
        scene = self._encode(obs)
        segs = scene[0]
        rel = parse_relation(text) if self.relations else RelationalPhrase(text, None)
        cands, parsed = self._candidates(scene, rel.base if rel.relation else text,
                                         relation_head=rel.relation is None)
        plain = self._attributes(scene, cands, parsed)
        lookalikes = self._lookalikes(scene, cands, plain, parsed)
        if rel.relation and cands:
            best_de = cands[0]["colour_de"]
            cands += [{**lk, "score": cands[0]["score"]} for lk in lookalikes  # the description's missed twins
                      if lk["type_score"] >= self.relation_lookalike[0]
                      and (best_de is None or lk["colour_de"] <= best_de + self.relation_lookalike[1])]
            cands, lookalikes = self._resolve(scene, cands, rel), []
        if not cands:
            raise GroundingError(f"`{text}` is not in view (no candidate scores >= {self.threshold})")
        chosen = np.isin(segs.seg, cands[0]["segments"])
        recovered, part_name = False, canonical_part(part) if part else None
        if part:
            in_part = self._part(segs, chosen, scene[2], scene[3], part_name)
            if in_part is not None and in_part.sum() >= self.min_points:
                chosen = in_part
            else:
                recovered = True
        info = {"candidates": [{k: v for k, v in c.items() if k != "segments"} for c in cands],
                "accept": self.threshold, "phrase": text, "colour": parsed.colour, "part_class": part_name,
                "relation": rel.relation,
                "lookalikes": [{k: v for k, v in c.items() if k != "segments"} for c in lookalikes]}
        return self._region(obs, segs, chosen, object_id, None if recovered else part, float(cands[0]["score"]),
                            recovered, info)

    def _encode(self, obs: Observation) -> tuple[Any, ...]:
        """The phrase-independent half: segments, their features, point features, tokens h0 and the
        same-object matrix ((S, S) bool)."""
        import torch

        segs = segment(obs, self.seg_cfg)
        f = segment_features(segs, self.n_points)
        T = torch.from_numpy
        with torch.no_grad():
            colour, valid = T(f.colour)[None], torch.ones(1, segs.n_segments, dtype=torch.bool)
            pf, h0, pair = self.net.encode_scene(T(f.points)[None], T(f.geo)[None], T(f.box)[None], colour, valid)
        return segs, (colour, valid), pf, h0, pair[0].numpy() > 0

    def _candidates(self, scene: tuple[Any, ...], text: str, relation_head: bool = True
                    ) -> tuple[list[dict[str, Any]], Any]:
        """The objects `text` names, best first: {score, points, centroid, segments}; and the parsed phrase.
        `relation_head=False`: every object the description fits (the network's relation term left out)."""
        import torch

        segs, (colour, valid), _, h0, same = scene
        parsed = parse_phrase(text)
        with torch.no_grad():
            emb = self.enc.encode([parsed.encoder_text or text])[None]  # (1, 1, D)
            ref = self.net.referents(h0, colour, valid, emb,
                                     torch.from_numpy(colour_query(parsed))[None, None],
                                     relation=relation_head)[0, 0].sigmoid().numpy()  # (S,)
        groups = _groups(ref > self.threshold, same)
        for s in np.flatnonzero((ref > self.threshold / 2) & (ref <= self.threshold)):  # a weak part joins its object
            for g in groups:
                if any(same[s, t] and same[t, s] for t in g):
                    g.append(int(s))
                    break
        cands = []
        for g in groups:
            m = np.isin(segs.seg, g)
            if m.sum() >= self.min_points:
                cands.append({"score": float(ref[g].max()), "points": int(m.sum()),
                              "centroid": [round(float(x), 4) for x in segs.points[m].mean(0)], "segments": g})
        cands.sort(key=lambda c: -c["score"])
        return cands, parsed

    def _attributes(self, scene: tuple[Any, ...], cands: list[dict[str, Any]], parsed: Any) -> np.ndarray | None:
        """Adds to each candidate what the verifier checks it by: `colour_de`, the ΔE (lightness weighted
        as the model's) between the phrase's colour and the nearer of the candidate's median and bright
        colours (None without a colour word), and `type_score`, the model's score for "the <type>" alone
        — the phrase's last catalogue type or fruit word (None when it names none: "the thing you cut with")."""
        import torch

        segs, (colour, valid), _, h0, same = scene
        noun = type_word(parsed.encoder_text)
        plain = None
        if noun is not None:
            with torch.no_grad():
                emb = self.enc.encode([f"the {noun}"])[None]
                plain = self.net.referents(h0, colour, valid, emb, torch.zeros(1, 1, 2, 4),
                                           relation=False)[0, 0].sigmoid().numpy()  # (S,)
        want = None if parsed.colour is None else srgb_to_lab(np.asarray(parsed.rgb()))
        w = np.asarray(LAB_W, np.float32)
        for c in cands:
            c["type_score"] = None if plain is None else round(float(plain[c["segments"]].max()), 4)
            c["colour_de"] = None
            if want is not None:
                lab = segs.lab[np.isin(segs.seg, c["segments"])]
                bright = lab[lab[:, 0] >= np.quantile(lab[:, 0], 2 / 3)].mean(0)
                c["colour_de"] = round(min(float(np.linalg.norm((x - want) * w)) for x in (np.median(lab, 0), bright)), 2)
        return plain

    def _lookalikes(self, scene: tuple[Any, ...], cands: list[dict[str, Any]], plain: np.ndarray | None,
                    parsed: Any) -> list[dict[str, Any]]:
        """Objects that are not candidates but whose "the <type>" score (`plain`, (S,)) is at least
        `lookalike_score`: {type_score, colour_de, points, centroid, segments} — the verifier's second look
        for a rival the phrase's description missed (a cup much smaller than the other), and the
        relational phrase's candidates the description missed."""
        if plain is None or not cands:
            return []
        segs, _, _, _, same = scene
        taken = {int(x) for c in cands for x in c["segments"]}
        out = []
        for g in _groups(plain >= self.lookalike_score, same):
            g = [s for s in g if s not in taken]
            m = np.isin(segs.seg, g)
            if m.sum() >= self.min_points:
                c = {"score": 0.0, "segments": g}
                out.append(c)
        self._attributes(scene, out, parsed)
        for c in out:
            m = np.isin(segs.seg, c["segments"])
            c.update(points=int(m.sum()), centroid=[round(float(x), 4) for x in segs.points[m].mean(0)])
            del c["score"]
        return out

    def _resolve(self, scene: tuple[Any, ...], cands: list[dict[str, Any]], rel: RelationalPhrase
                 ) -> list[dict[str, Any]]:
        """The description's candidates re-ordered and re-scored by the phrase's relation (relations.py);
        [] when the reference of `next_to` is not in view."""
        segs = scene[0]
        ref_xy = None
        if rel.relation == "next_to":
            refs, _ = self._candidates(scene, rel.reference or "")
            if not refs:
                return []
            ref_xy = np.asarray(refs[0]["centroid"][:2])
        pts = [segs.points[np.isin(segs.seg, c["segments"])] for c in cands]
        order, scores = resolve([c["score"] for c in cands], pts, rel.relation or "", ref_xy, self.relation_cfg)
        return [{**cands[i], "score": scores[i], "description_score": cands[i]["score"]} for i in order]

    def _part(self, segs: Segments, chosen: np.ndarray, pf: Any, h0: Any, part_name: str | None) -> np.ndarray | None:
        """(N,) bool: the chosen object's points whose part class is `part_name`, or None (unknown part)."""
        import torch

        if part_name is None:
            return None
        k = 1 + PARTS.index(part_name)
        out = np.zeros(len(segs.seg), bool)
        for s in np.unique(segs.seg[chosen]):
            idx = np.flatnonzero(segs.seg == s)
            c = segs.points[idx].mean(0)
            with torch.no_grad():
                f = self.net.point(torch.from_numpy(point_features(segs, idx, c)))  # (M, h)
                cls = self.net.parts(f, h0[0, int(s)]).argmax(-1).numpy()
            out[idx[cls == k]] = True
        return out

    @staticmethod
    def _region(obs: Observation, segs: Segments, chosen: np.ndarray, object_id: str, part: str | None,
                score: float, recovered: bool, info: dict[str, Any]) -> Region:
        H, W = segs.shape
        mask = np.zeros(H * W, bool)
        mask[segs.pix[chosen]] = True
        rgb = obs.rgb.reshape(-1, 3)[segs.pix[chosen]].astype(np.float32) / 255.0
        return Region(object_id, part, segs.points[chosen], rgb, mask.reshape(H, W), score=score,
                      recovered=recovered, info=info)
