"""Rerun trace logger for BridgeACT runs (``bridgeact run ... --rerun OUT.rrd``).

One :class:`Tracer` writes one ``.rrd`` file through its own ``rr.RecordingStream`` (never
the global recording, never a viewer, never the network), so several runs in one process
do not mix. ``Tracer(None)`` is a disabled tracer: every method returns at once. The stream
goes to a temporary file beside the target (``.OUT.rrd.<pid>.<id>.tmp``) that :meth:`Tracer.close`
renames over ``OUT.rrd`` (``os.replace``) once it is flushed: a reader, or a second run writing
the same path, sees a whole recording or none, never a half-written one.

Timelines: ``tick`` (sequence, behaviour-tree tick) and ``sim_time`` (duration, seconds of
simulated time), set by :meth:`Tracer.set_time`. Entity layout (see docs/tracing.md):

    /bt/<root>/<child>/...   per-node status scalar (INVALID=0, RUNNING=1, SUCCESS=2,
                             FAILURE=-1), and on every status transition a TextLog and a
                             StateChange (RUNNING / SUCCESS / FAILURE; INVALID ends the lane)
    /bt_text                 the whole tree as text (TextDocument) whenever it changes
    /world/camera            Transform3D + Pinhole; /rgb (Image), /depth (DepthImage)
    /world/scene_cloud       Points3D (any entity via log_points)
    /world/tcp               Transform3D + axes;  /world/tcp_path  LineStrips3D
    /robot/gripper_width     Scalars (metres)
    /world/objects/<id>      Transform3D + axes
    /world/flow/...          LineStrips3D per query + Points3D of the start points
    /world/grasp/...         Transform3D + axes + a gripper-shaped LineStrips3D
    /events/...              TextLog (recoveries, failures, ...)

Every recording carries a blueprint (runtime/trace_layout.py: `blueprint()`, the viewer's layout): the 3D
world, the camera's RGB and depth, the behaviour tree as a state timeline, events as text (docs/tracing.md).

The behaviour tree's half of the logging is runtime/trace_tree.py (`TreeTrace`). Only the runtime's trace
modules (this one, trace_tree, trace_layout, trace_plot) import rerun.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from bridgeact.runtime.trace_layout import blueprint  # the viewer layout
from bridgeact.runtime.trace_tree import STATUS_VALUE, TreeTrace, _NodeState, sanitize_part

__all__ = ["Tracer", "blueprint", "entity_paths", "sanitize_part", "STATUS_VALUE"]

_LEVELS = {
    "TRACE": "TRACE", "DEBUG": "DEBUG", "INFO": "INFO", "WARN": "WARN", "WARNING": "WARN",
    "ERROR": "ERROR", "CRITICAL": "CRITICAL", "FATAL": "CRITICAL",
}

# TCP path: a new point only after this much motion; the strip is re-sent at most every
# _PATH_RESEND_TICKS ticks (it is O(points) to send), and holds at most _PATH_MAX points.
_PATH_MIN_STEP_M = 0.002
_PATH_RESEND_TICKS = 5
_PATH_MAX = 2000
_POSE_EPS = 1e-5



def _entity(path: str) -> str:
    """Normalise a user-given entity path ('world/x' or '/world/x') part by part."""
    parts = [sanitize_part(p) for p in str(path).split("/") if p]
    return "/" + "/".join(parts) if parts else "/unnamed"


def _colors_u8(colors: np.ndarray | None, n: int) -> np.ndarray | None:
    if colors is None:
        return None
    c = np.asarray(colors)
    if c.ndim == 1:
        c = np.broadcast_to(c, (n, c.shape[0]))
    if np.issubdtype(c.dtype, np.floating):
        c = (np.clip(np.nan_to_num(c), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    else:
        c = np.clip(c, 0, 255).astype(np.uint8)
    return c


class Tracer(TreeTrace):
    """Writes a Rerun recording of one run; ``path=None`` makes every method a no-op."""

    def __init__(self, path: str | None, run_name: str = "bridgeact",
                 camera_every_ticks: int = 10, *, jpeg_quality: int | None = 85) -> None:
        self.enabled: bool = path is not None
        self.path = None if path is None else str(path)
        self.camera_every_ticks = max(1, int(camera_every_ticks))
        self.jpeg_quality = jpeg_quality
        self.tick = 0
        self.sim_time_s = 0.0
        self._closed = False
        self._rec: Any = None
        if not self.enabled:
            return
        import rerun as rr  # imported lazily: a disabled tracer costs nothing

        from bridgeact.runtime.safe_io import temp_path_for

        self._rr = rr
        Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._tmp = temp_path_for(self.path)  # renamed over self.path by close()
        # A fresh recording_id per tracer: rerun's default id is shared process-wide.
        self._rec = rr.RecordingStream(run_name, recording_id=str(uuid.uuid4()),
                                       make_default=False, make_thread_default=False)
        self._rec.save(str(self._tmp), default_blueprint=blueprint())
        self._rec.set_time("tick", sequence=0)
        self._rec.set_time("sim_time", duration=0.0)
        self._nodes: dict[Any, _NodeState] = {}      # py_trees node.id -> state
        self._used_paths: set[str] = set()
        self._tree_sig: tuple | None = None
        self._tree_status_sig: tuple | None = None
        self._text_tick: int | None = None
        self._text_pending: Any = None
        self._gripper: tuple[list[int], list[float], list[float]] = ([], [], [])
        self._tcp_T: np.ndarray | None = None
        self._scalar_flush_tick = 0
        self._last_camera_tick: int | None = None
        self._cam_K: np.ndarray | None = None
        self._cam_res: tuple[int, int] | None = None
        self._cam_T: np.ndarray | None = None
        self._path_pts: list[np.ndarray] = []
        self._path_dirty = False
        self._path_sent_tick: int | None = None
        self._object_poses: dict[str, np.ndarray] = {}
        self._static_axes: set[str] = set()

    # ------------------------------------------------------------------ time
    def set_time(self, tick: int, sim_time_s: float) -> None:
        if not self.enabled or self._closed:
            return
        self.tick = int(tick)
        self.sim_time_s = float(sim_time_s)
        self._rec.set_time("tick", sequence=self.tick)
        self._rec.set_time("sim_time", duration=self.sim_time_s)

    # ---------------------------------------------------------------- camera
    def log_camera(self, tick: int, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray,
                   T_world_cam: np.ndarray, *, camera_xyz: str = "RDF") -> None:
        """RGB (HxWx3/4 uint8), depth (HxW metres), K (3x3), T_world_cam (4x4).

        Logged only every ``camera_every_ticks`` ticks. ``camera_xyz`` is the camera-frame
        convention: "RDF" = OpenCV (x right, y down, z forward); "RUB" = OpenGL.
        Depth is stored as uint16 millimetres (``meter=1000``); 0 means no reading.
        """
        if not self.enabled or self._closed:
            return
        tick = int(tick)
        if self._last_camera_tick is not None and tick - self._last_camera_tick < self.camera_every_ticks:
            return
        self._last_camera_tick = tick
        rr, rec = self._rr, self._rec
        depth = np.asarray(depth, dtype=np.float32)
        h, w = depth.shape[:2]
        K = np.asarray(K, dtype=np.float64).reshape(3, 3)
        T = np.asarray(T_world_cam, dtype=np.float64).reshape(4, 4)
        if self._cam_T is None or not np.allclose(T, self._cam_T, atol=1e-7):
            self._cam_T = T.copy()
            rec.log("/world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        if self._cam_K is None or self._cam_res != (w, h) or not np.allclose(K, self._cam_K):
            self._cam_K, self._cam_res = K.copy(), (w, h)
            rec.log("/world/camera", rr.Pinhole(image_from_camera=K, resolution=[w, h],
                                                camera_xyz=getattr(rr.ViewCoordinates, camera_xyz),
                                                image_plane_distance=0.1))
        rgb = np.asarray(rgb)
        if rgb.ndim == 3 and rgb.shape[-1] == 4:  # pybullet returns RGBA
            rgb = rgb[..., :3]
        img = rr.Image(np.ascontiguousarray(rgb))
        if self.jpeg_quality is not None and rgb.dtype == np.uint8:
            img = img.compress(jpeg_quality=self.jpeg_quality)
        rec.log("/world/camera/rgb", img)
        mm = np.nan_to_num(depth * 1000.0, nan=0.0, posinf=0.0, neginf=0.0)
        rec.log("/world/camera/depth",
                rr.DepthImage(np.clip(mm, 0, 65535).astype(np.uint16), meter=1000.0))

    # ---------------------------------------------------------------- points
    def log_points(self, entity: str, points: np.ndarray, colors: np.ndarray | None = None,
                   radius: float = 0.003) -> None:
        if not self.enabled or self._closed:
            return
        pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        cols = _colors_u8(colors, len(pts))
        ok = np.isfinite(pts).all(axis=1)
        if not ok.all():
            pts = pts[ok]
            cols = None if cols is None else cols[ok]
        self._rec.log(_entity(entity), self._rr.Points3D(pts, colors=cols, radii=radius))

    # ------------------------------------------------------------------- tcp
    def _axes_once(self, entity: str, length: float) -> None:
        if entity not in self._static_axes:
            self._static_axes.add(entity)
            self._rec.log(entity, self._rr.TransformAxes3D(length), static=True)

    def log_tcp(self, T_world_ee: np.ndarray, gripper_width_m: float) -> None:
        if not self.enabled or self._closed:
            return
        rr, rec = self._rr, self._rec
        T = np.asarray(T_world_ee, dtype=np.float64).reshape(4, 4)
        self._axes_once("/world/tcp", 0.05)
        if self._tcp_T is None or np.max(np.abs(T - self._tcp_T)) >= _POSE_EPS:
            self._tcp_T = T.copy()
            rec.log("/world/tcp", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        # buffered, sent as columns with the status scalars (one value per call)
        self._gripper[0].append(self.tick)
        self._gripper[1].append(self.sim_time_s)
        self._gripper[2].append(float(gripper_width_m))
        p = T[:3, 3].astype(np.float32)
        if not self._path_pts or np.linalg.norm(p - self._path_pts[-1]) >= _PATH_MIN_STEP_M:
            self._path_pts.append(p)
            if len(self._path_pts) > _PATH_MAX:
                del self._path_pts[: len(self._path_pts) - _PATH_MAX]
            self._path_dirty = True
        if self._path_dirty and (self._path_sent_tick is None
                                 or self.tick - self._path_sent_tick >= _PATH_RESEND_TICKS):
            self._send_path()

    def _send_path(self) -> None:
        if len(self._path_pts) >= 1:
            self._rec.log("/world/tcp_path", self._rr.LineStrips3D(
                [np.stack(self._path_pts)], colors=[(40, 200, 255)], radii=0.002))
        self._path_dirty = False
        self._path_sent_tick = self.tick

    # --------------------------------------------------------------- objects
    def log_object_poses(self, poses: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        """id -> (position (3,), quaternion xyzw (4,)); unchanged poses are not re-logged."""
        if not self.enabled or self._closed:
            return
        rr = self._rr
        for oid, (pos, quat) in poses.items():
            v = np.concatenate([np.asarray(pos, np.float64).ravel()[:3],
                                np.asarray(quat, np.float64).ravel()[:4]])
            prev = self._object_poses.get(oid)
            if prev is not None and np.max(np.abs(prev - v)) < _POSE_EPS:
                continue
            self._object_poses[oid] = v
            ent = f"/world/objects/{sanitize_part(oid)}"
            self._axes_once(ent, 0.04)
            self._rec.log(ent, rr.Transform3D(translation=v[:3], quaternion=rr.Quaternion(xyzw=v[3:])))

    # ------------------------------------------------------------------ flow
    def log_flow(self, entity: str, flow: np.ndarray, color=(255, 120, 0)) -> None:
        """flow (Nq, T, 3): one strip per query point, plus its start point at <entity>/start."""
        if not self.enabled or self._closed:
            return
        f = np.asarray(flow, dtype=np.float32)
        if f.ndim != 3 or f.shape[-1] != 3:
            raise ValueError(f"log_flow: flow must have shape (Nq, T, 3), got {f.shape}")
        ent = _entity(entity)
        self._rec.log(ent, self._rr.LineStrips3D(f, colors=[color], radii=0.0015))
        self._rec.log(ent + "/start", self._rr.Points3D(f[:, 0], colors=[color], radii=0.003))

    # ----------------------------------------------------------------- grasp
    def log_grasp(self, entity: str, T_world_grasp: np.ndarray, width_m: float) -> None:
        """Gripper outline in the grasp frame: z = approach (fingertips at the origin),
        y = closing direction, drawn with fingers ``width_m`` apart."""
        if not self.enabled or self._closed:
            return
        rr = self._rr
        T = np.asarray(T_world_grasp, dtype=np.float64).reshape(4, 4)
        y, f, s = 0.5 * float(width_m), 0.045, 0.09
        strips = [
            [[0, -y, 0], [0, -y, -f], [0, y, -f], [0, y, 0]],  # fingers + palm
            [[0, 0, -f], [0, 0, -s]],                           # stem
        ]
        ent = _entity(entity)
        self._rec.log(ent, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
                      rr.TransformAxes3D(0.03),
                      rr.LineStrips3D(strips, colors=[(60, 220, 60)], radii=0.002))

    # ---------------------------------------------------------------- events
    def log_event(self, entity: str, text: str, level: str = "INFO") -> None:
        if not self.enabled or self._closed:
            return
        lvl = _LEVELS.get(str(level).upper(), "INFO")
        self._rec.log(_entity(entity), self._rr.TextLog(str(text), level=lvl))

    # ----------------------------------------------------------------- close
    def close(self) -> None:
        """Flush buffered data, close the file and move it into place (module note). Idempotent."""
        if not self.enabled or self._closed:
            return
        self._closed = True
        try:
            if self._text_pending is not None:
                sig = self._tree_sig or ()
                self._log_tree_text(self._text_pending, sig, tuple(x[:2] for x in sig))
            self._flush_scalars()
            if self._path_dirty:
                self._send_path()
            if self._nodes:  # node entities in depth-first tree order (for timeline plots)
                order = "\n".join(st.entity for st in self._nodes.values())
                self._rec.log("/bt_order", self._rr.TextDocument(order), static=True)
            self._rec.flush()
        finally:
            self._rec.disconnect()
            self._rec = None
            if self._tmp.exists():
                os.replace(self._tmp, self.path)

    def __enter__(self) -> "Tracer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def entity_paths(rrd_path: str | Path) -> set[str]:
    """The entity paths in the first recording of an .rrd file (e.g. {'/bt/root', ...}).

    Uses the rerun 0.41 reader (``rerun.chunk.RrdReader``): the footer manifest's schema
    when present, else a scan of the chunk stream. Raises on an unreadable file.
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(str(rrd_path))
    try:
        paths = reader.store().schema().entity_paths()
    except Exception:  # no footer/manifest (e.g. a file whose writer was killed)
        paths = {c.entity_path for c in reader.stream()}
    return {str(p) for p in paths}
