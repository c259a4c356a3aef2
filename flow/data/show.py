"""`bridgeact data show`: one sample (scene cloud + flow) as a picture, drawn with OpenCV.

Two panels from virtual pinhole cameras looking at the queries' centroid — an
oblique view and a top view. Scene points are splatted far-to-near in their
colours; each query's flow is a polyline from its start (dot) to its end,
tool rows orange→red, target rows cyan→blue.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

TOOL_COL = ((0, 165, 255), (0, 0, 230))  # BGR start → end
TARGET_COL = ((255, 255, 0), (255, 60, 0))


def load_sample(dataset: str | os.PathLike, index: int = 0, split: str | None = None) -> dict[str, Any]:
    """Sample `index` (global, or within `split`) of a built dataset directory."""
    root = Path(dataset)
    with open(root / "manifest.json") as f:
        man = json.load(f)
    gi = man["split"][split][index] if split else index
    for name in man["shards"]:
        with np.load(root / name) as z:
            n = len(z["text"])
            if gi < n:
                out: dict[str, Any] = {}
                for key in ("scene", "tool", "target"):
                    o = z[key + "_off"]
                    out[key] = z[key][o[gi]:o[gi + 1]]
                qo = z["tool_off"][gi] + z["target_off"][gi]
                out["flow"] = z["flow"][qo:qo + len(out["tool"]) + len(out["target"])]
                for key in ("text", "op", "episode", "object_instance", "camera"):
                    if key in z.files:
                        out[key] = str(z[key][gi])
                out["index"] = index
                return out
            gi -= n
    raise IndexError(f"{dataset}: sample {index} out of range (n = {man['n']})")


def _look(eye: np.ndarray, at: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    f = at - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-6:
        r = np.cross(f, [1.0, 0.0, 0.0])
    r /= np.linalg.norm(r)
    d = np.cross(f, r)
    R = np.stack([r, d, f])  # world → cam rows
    return np.c_[R, -R @ eye]


def _panel(sample: dict[str, Any], eye_dir: np.ndarray, size: tuple[int, int], title: str) -> np.ndarray:
    W, H = size
    scene, flow = sample["scene"], sample["flow"]
    nt = len(sample["tool"])
    c = flow[:, 0].mean(0)
    extent = max(0.25, float(np.percentile(np.linalg.norm(scene[:, :3] - c, axis=1), 90)))
    eye = c + eye_dir / np.linalg.norm(eye_dir) * extent * 2.6
    M = _look(eye, c, up=(0, 0, 1) if abs(eye_dir[2]) < 0.95 * np.linalg.norm(eye_dir) else (1, 0, 0))
    f = 0.9 * W
    K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]])

    def proj(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pc = P @ M[:, :3].T + M[:, 3]
        z = np.clip(pc[:, 2], 1e-3, None)
        uv = (pc @ K.T)[:, :2] / z[:, None]
        return uv, pc[:, 2]

    img = np.full((H, W, 3), 255, np.uint8)
    uv, z = proj(scene[:, :3].astype(np.float64))
    order = np.argsort(-z)
    r = max(1, int(round(W / 260)))
    for i in order:
        if z[i] <= 0:
            continue
        col = tuple(int(255 * x) for x in scene[i, 3:6][::-1])
        cv2.circle(img, (int(uv[i, 0]), int(uv[i, 1])), r, col, -1, cv2.LINE_AA)
    T = flow.shape[1]
    for q in range(len(flow)):
        cs, ce = TOOL_COL if q < nt else TARGET_COL
        fuv, _ = proj(flow[q].astype(np.float64))
        for t in range(T - 1):
            a = t / max(1, T - 2)
            col = tuple(int((1 - a) * cs[k] + a * ce[k]) for k in range(3))
            cv2.line(img, tuple(int(v) for v in fuv[t]), tuple(int(v) for v in fuv[t + 1]), col, 1, cv2.LINE_AA)
        cv2.circle(img, tuple(int(v) for v in fuv[0]), 2, cs, -1, cv2.LINE_AA)
        cv2.circle(img, tuple(int(v) for v in fuv[-1]), 2, ce, -1, cv2.LINE_AA)
    cv2.putText(img, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (40, 40, 40), 1, cv2.LINE_AA)
    return img


def render_sample(sample: dict[str, Any], width: int = 960, height: int = 480) -> np.ndarray:
    """BGR image: oblique + top panels and a caption."""
    w = width // 2
    a = _panel(sample, np.array([1.0, -0.6, 0.8]), (w, height), "oblique")
    b = _panel(sample, np.array([0.0, 0.0, 1.0]), (w, height), "top (x up)")
    img = np.hstack([a, b])
    cap = np.full((48, img.shape[1], 3), 245, np.uint8)
    disp = np.linalg.norm(sample["flow"][:, -1] - sample["flow"][:, 0], axis=1)
    nt = len(sample["tool"])
    text = f"\"{sample.get('text', '')}\"   op={sample.get('op', '')}   camera={sample.get('camera', '?')}"
    text2 = (f"{sample.get('episode', '')}  tool {nt} pts (orange->red, moves {1000 * np.median(disp[:nt]):.0f} mm)  "
             f"target {len(sample['target'])} pts (cyan->blue, {1000 * np.median(disp[nt:]):.0f} mm)  "
             f"scene {len(sample['scene'])} pts")
    cv2.putText(cap, text, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    cv2.putText(cap, text2, (8, 38), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (60, 60, 60), 1, cv2.LINE_AA)
    return np.vstack([img, cap])
