"""The grounding network: candidate-segment tokens + a phrase → which segments the phrase names,
which segments belong to one object, and each point's part.

  point encoder  a PointNet: per-point MLP (7 → 32 → 64), max-pooled per segment
  token          MLP([pooled (64), geo (20)]) → h (B, S, d)            phrase-independent
  pair head      MLP([h_i + h_j, |h_i − h_j|, gap and colour distance (7)]) → same object logit (B, S, S)
  object context each segment's object — the segments the pair head joins to it — pooled: their mean
                 token and the union's box (centre, size, point count) → h0 = h + MLP(context); so a
                 cup's wall knows the whole cup's size and place
  part head      MLP([point feature (64), h0 of its segment]) → part logits (…, 1 + len(PARTS))
  query          phrase embedding (text_dim) and its colour queries → a phrase token; per segment,
                 the colour distances between the segment and each colour query are added to h0
  transformer    n_layers of self-attention over [phrase token, segment tokens] (B·Q, 1 + S, d)
  referent head  Linear(d → 1) per segment token: the phrase's description fits this segment
  relation head  from the phrase token: weights w over each token's object attributes (x, y, distance
                 from the robot, log volume, distance from a reference object the phrase names — found
                 by a softmax over the tokens) and a gate g; a token's relation score r = w · attributes,
                 and the final logit adds g · τ · (r − softmax-max of r over the fitting tokens): among
                 the objects the description fits, the extreme one along the learned direction stays
                 named, the others drop ("the cup on the left", "the bigger bowl", "next to the plate")

Relations ("on the left", "the bigger", "next to the plate") are learned from the tokens' positions
and sizes in h0 through attention; colours are compared as numbers (Lab), so a colour word never
seen in training works as well as a seen one.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from bridgeact.grounding.learned.features import N_GEO, N_POINT_FEATURES
from bridgeact.grounding.lexicon import PARTS

N_PART_CLASSES = 1 + len(PARTS)  # 0 = no part (the object's body)
N_ATTRIBUTES = 5  # x, y, distance from the robot base, log volume, distance from the reference
LAB_W = (0.5, 1.0, 1.0)  # lightness counts half in colour distances: shading changes it


@dataclass(frozen=True)
class GroundingNetConfig:
    d: int = 64
    n_layers: int = 3
    n_heads: int = 4
    text_dim: int = 384
    point_hidden: int = 64
    dropout: float = 0.0
    relation_head: bool = True

    def __post_init__(self) -> None:
        if self.d <= 0 or self.d % self.n_heads:
            raise ValueError(f"`d` must be a positive multiple of `n_heads` ({self.n_heads}), got {self.d}")
        if self.n_layers < 1:
            raise ValueError(f"`n_layers` must be >= 1, got {self.n_layers}")
        if self.text_dim <= 0 or self.point_hidden <= 0:
            raise ValueError(f"`text_dim` and `point_hidden` must be > 0, got {self.text_dim}, {self.point_hidden}")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"`dropout` must be in [0, 1), got {self.dropout}")

    def to_dict(self) -> dict:
        return asdict(self)


def _mlp(*dims: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers[:-1])


def colour_distances(colour: Tensor, query: Tensor) -> Tensor:
    """Segment colours (B, S, 2, 3) Lab, queries (B, Q, 2, 4) (Lab, present) → (B, Q, S, 12):
    per query colour, weighted ΔE to the segment's median and bright colour / 50, the bright colour's
    difference / 100 (3), and the present flag — all zero when the phrase names no such colour."""
    w = colour.new_tensor(LAB_W)
    q = query[:, :, None, :, None, :3]  # (B, Q, 1, 2, 1, 3)
    c = colour[:, None, :, None, :, :]  # (B, 1, S, 1, 2, 3)
    de = (((c - q) * w) ** 2).sum(-1).clamp_min(1e-6).sqrt() / 50.0  # (B, Q, S, 2, 2)
    diff = (colour[:, None, :, None, 1] - query[:, :, None, :, :3]) / 100.0  # (B, Q, S, 2, 3)
    present = query[:, :, None, :, 3:4].expand(-1, -1, colour.shape[1], -1, -1)  # (B, Q, S, 2, 1)
    out = torch.cat([de, diff, present], dim=-1) * present  # (B, Q, S, 2, 6)
    return out.flatten(-2)


def pair_geometry(box: Tensor, colour: Tensor) -> Tensor:
    """Boxes (B, S, 6), colours (B, S, 2, 3) → (B, S, S, 7): per-axis gap between the boxes / 5 cm,
    centre offset magnitude / 10 cm (3), bright-colour ΔE / 50."""
    lo, hi = box[..., :3], box[..., 3:]
    gap = (torch.maximum(lo[:, :, None], lo[:, None]) - torch.minimum(hi[:, :, None], hi[:, None])).clamp_min(0) * 20
    centre = (lo + hi) / 2
    off = (centre[:, :, None] - centre[:, None]).abs() * 10
    w = colour.new_tensor(LAB_W)
    de = (((colour[:, :, None, 1] - colour[:, None, :, 1]) * w) ** 2).sum(-1, keepdim=True).clamp_min(1e-6).sqrt() / 50
    return torch.cat([gap, off, de], dim=-1)


class GroundingNet(nn.Module):
    def __init__(self, cfg: GroundingNetConfig = GroundingNetConfig()) -> None:
        super().__init__()
        self.cfg = cfg
        d, h = cfg.d, cfg.point_hidden
        self.point = nn.Sequential(_mlp(N_POINT_FEATURES, 32, h), nn.ReLU())
        self.token = _mlp(h + N_GEO, d, d)
        self.pair = _mlp(2 * d + 7, 64, 1)
        self.context = _mlp(d + 7, d, d)
        self.part = _mlp(h + d, 64, N_PART_CLASSES)
        self.text = nn.Linear(cfg.text_dim, d)
        self.query_colour = nn.Linear(8, d)
        self.token_colour = nn.Linear(12, d)
        layer = nn.TransformerEncoderLayer(d, cfg.n_heads, 2 * d, cfg.dropout, batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, cfg.n_layers, enable_nested_tensor=False)
        self.referent = nn.Linear(d, 1)
        if cfg.relation_head:
            self.relation = nn.Linear(d, N_ATTRIBUTES + 1)  # attribute weights w and the gate g
            self.reference = nn.Linear(d, 1)
            self.log_tau = nn.Parameter(torch.tensor(3.0))  # τ ≈ 20 per unit of attribute

    def encode_scene(self, points: Tensor, geo: Tensor, box: Tensor, colour: Tensor, seg_mask: Tensor
                     ) -> tuple[Tensor, Tensor, Tensor]:
        """points (B, S, P, 7), geo (B, S, 20), box (B, S, 6), colour (B, S, 2, 3), seg_mask (B, S) →
        per-point features (B, S, P, h), tokens h0 (B, S, d), same-object logits (B, S, S)."""
        f = self.point(points)
        h = self.token(torch.cat([f.amax(2), geo], dim=-1))
        pair = self.pairs(h, box, colour)
        same = (pair.detach() > 0) & seg_mask[:, None, :]
        same = same | torch.eye(same.shape[1], dtype=torch.bool)[None]
        w = same.float()
        ctx = (w @ h) / w.sum(-1, keepdim=True)
        big = torch.finfo(box.dtype).max
        lo = torch.where(same[..., None], box[:, None, :, :3], box.new_tensor(big)).amin(2)
        hi = torch.where(same[..., None], box[:, None, :, 3:], box.new_tensor(-big)).amax(2)
        n = (w * (5 * geo[:, None, :, 6]).exp()).sum(-1, keepdim=True).log()  # geo[6] = log(count) / 5
        obj = torch.cat([(lo + hi) / 2 - lo.new_tensor([0.55, 0.0, 0.0]), (hi - lo) * 10, n / 5], dim=-1)
        self._objects = ((lo + hi) / 2, hi - lo)  # (B, S, 3) centre, size of each token's object, m
        return f, h + self.context(torch.cat([ctx, obj], dim=-1)), pair

    def pairs(self, h0: Tensor, box: Tensor, colour: Tensor) -> Tensor:
        """(B, S, S) logits: segments i and j are one object."""
        a, b = h0[:, :, None], h0[:, None]
        S = h0.shape[1]
        x = torch.cat([(a + b).expand(-1, -1, S, -1), (a - b).abs(), pair_geometry(box, colour)], dim=-1)
        return self.pair(x).squeeze(-1)

    def parts(self, point_f: Tensor, h0: Tensor) -> Tensor:
        """point_f (…, P, h), h0 (…, d) of their segment → part logits (…, P, N_PART_CLASSES)."""
        return self.part(torch.cat([point_f, h0[..., None, :].expand(*point_f.shape[:-1], -1)], dim=-1))

    def referents(self, h0: Tensor, colour: Tensor, seg_mask: Tensor, text: Tensor, query: Tensor,
                  relation: bool = True) -> Tensor:
        """h0 (B, S, d), colour (B, S, 2, 3), seg_mask (B, S) True = a real segment, text (B, Q, text_dim),
        query (B, Q, 2, 4) → (B, Q, S) logits: the phrase names segment s. `relation=False` leaves the
        relation head's term out: every segment the description fits, not only the extreme one."""
        B, S, d = h0.shape
        Q = text.shape[1]
        tok = h0[:, None] + self.token_colour(colour_distances(colour, query))  # (B, Q, S, d)
        phrase = self.text(text) + self.query_colour(query.flatten(-2))  # (B, Q, d)
        x = torch.cat([phrase[:, :, None], tok], dim=2).reshape(B * Q, 1 + S, d)
        pad = torch.cat([seg_mask.new_ones(B, 1), seg_mask], dim=1)  # (B, 1 + S)
        pad = ~pad[:, None].expand(-1, Q, -1).reshape(B * Q, 1 + S)
        y = self.encoder(x, src_key_padding_mask=pad)
        fit = self.referent(y[:, 1:]).squeeze(-1)  # (B·Q, S)
        if self.cfg.relation_head and relation:
            fit = fit + self._relation(y, fit, seg_mask, B, Q)
        return fit.reshape(B, Q, S)

    def _relation(self, y: Tensor, fit: Tensor, seg_mask: Tensor, B: int, Q: int) -> Tensor:
        """(B·Q, S) the relation head's term (see the module docstring)."""
        centre, size = (t[:, None].expand(-1, Q, -1, -1).reshape(B * Q, -1, 3) for t in self._objects)
        valid = seg_mask[:, None].expand(-1, Q, -1).reshape(B * Q, -1)
        neg = torch.finfo(y.dtype).min
        ref_p = self.reference(y[:, 1:]).squeeze(-1).masked_fill(~valid, neg).softmax(-1)  # (B·Q, S)
        ref_c = (ref_p[..., None] * centre).sum(1, keepdim=True)  # (B·Q, 1, 3)
        attr = torch.stack([centre[..., 0], centre[..., 1], centre[..., :2].norm(dim=-1),
                            size.clamp_min(1e-3).log().sum(-1) / 10, (centre - ref_c)[..., :2].norm(dim=-1)],
                           dim=-1)  # (B·Q, S, 5)
        wg = self.relation(y[:, 0])  # (B·Q, 6)
        r = (attr * wg[:, None, :N_ATTRIBUTES]).sum(-1)  # (B·Q, S)
        tau = self.log_tau.exp()
        log_fit = F.logsigmoid(fit).masked_fill(~valid, neg)
        top = torch.logsumexp(tau * r + log_fit, dim=-1, keepdim=True) / tau  # soft max of r over fitting tokens
        return torch.sigmoid(wg[:, N_ATTRIBUTES:]) * tau * (r - top)
