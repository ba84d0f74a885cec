"""The rerun recording of a plan or a simulated session (the ``viz`` extra).

Entity tree (``L`` is a session's label: ``plan``, ``cubic``/``linear``, ``static``/``replan``):

* ``/world/L`` — the 3D space of one session, z up (the MuJoCo world). Frames are named
  (rerun's transform frames, ``L/`` prefixed so sessions do not mix): ``/world/L/mount`` places
  the URDF's ``L/base_link`` in the world; the URDF's own joints (static ones in
  ``/world/L/tf_static``, the six revolute ones over time in ``/world/L/robot/joints/<joint>``)
  lead to ``L/base`` (the UR controller's base frame) and ``L/tool0``; ``/world/L/camera``
  is camera → robot, ``L/base`` → ``L/camera`` (RealSense/OpenCV axes), whose pinhole
  ``L/camera/image`` carries the depth image.
* ``/world/L/robot`` — the arm's geometry from the URDF (``rerun.urdf``), animated.
* ``/world/L/camera/...`` — in ``L/camera``: ``depth`` (image), ``points`` (cloud),
  ``self_filtered`` (pixels on the robot), ``profile`` (samples the fit kept / dropped),
  ``fit`` (the planned waypoints; ``fit_guides`` the replanner's guide lines), ``normals``
  (a surface plan's outward normals every 10 mm), ``fit_now`` (the stroke where the latest
  frame puts it: the cubic on its line, or the displaced surface plan).
* ``/world/L/plan/...`` — in ``L/base``: ``path`` and ``tool_frames`` of the plan, ``replanned``
  (each replanned remainder, over time).
* ``/world/L/tcp`` (over time) and ``/world/L/executed`` — the executed TCP, world frame.
* ``/world/L/body`` — the mannequin's back (base frame), ``/world/L/markers``.
* ``/plots/<quantity>/L`` — ``force_n`` (every 2 ms step), ``theta_error_deg`` (every stroke
  step the paper's measurement uses), ``replan_latency_ms``, ``surface_offset_mm``;
  ``/events/L`` — the replanner's decisions as text.

Timelines: ``sim_time`` (s of simulated time, each session from 0), and ``waypoint`` for a
plan without a simulation (the arm at each waypoint's IK solution).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._optional import require
from ..camera import Intrinsics
from . import geometry as geo
from .plan_entities import log_fit, log_path

F64 = NDArray[np.float64]

__all__ = ["RerunView"]

_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
_COLORS = {
    "cubic": (40, 160, 255),
    "linear": (255, 140, 30),
    "static": (255, 140, 30),
    "replan": (40, 160, 255),
    "plan": (40, 160, 255),
}


def _rgb(label: str) -> tuple[int, int, int]:
    return _COLORS.get(label, (200, 200, 200))


class RerunView:
    """One rerun recording: spawned viewer (``spawn``), ``.rrd`` file (``save``), or both.

    ``rate_hz``: sim-time rate of the arm's pose and the TCP (the force goes in at every step);
    ``depth_hz``: rate of the replanning loop's depth frames (images and clouds are the
    heavy part of a recording). Raises :class:`InputError` naming the ``viz`` extra when rerun
    cannot be imported."""

    def __init__(
        self,
        application_id: str = "backstroke",
        *,
        spawn: bool = False,
        save: str | None = None,
        rate_hz: float = 25.0,
        depth_hz: float = 2.0,
        cloud_step_px: int = 4,
    ) -> None:
        rr = require("rerun")
        self.rr = rr
        self.rate_hz, self.depth_hz, self.cloud_step_px = rate_hz, depth_hz, cloud_step_px
        import datetime

        # chunks at most once a second of wall time (the default 0.2 s makes thousands of
        # small chunks when a loaded machine runs the simulation slowly)
        batcher = rr.ChunkBatcherConfig(
            flush_tick=datetime.timedelta(seconds=1.0), flush_num_bytes=8 << 20
        )
        self.rec = rr.RecordingStream(
            application_id, recording_id=application_id, batcher_config=batcher
        )
        # sim_time is the clock; the wall clock of each log call would only add bytes
        rr.set_log_time_enabled(False, recording=self.rec)
        sinks: list[Any] = []
        if spawn:
            self.rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        if save:
            sinks.append(rr.FileSink(str(save)))
        self.rec.set_sinks(*sinks)
        self.save_path = save
        self.labels: list[str] = []
        self._buffers: dict[str, tuple[list[float], list[F64], list[F64]]] = {}
        self._closed = False
        self._eyes: dict[str, tuple[list[float], list[float]]] = {}
        self._robot: dict[str, Any] = {}
        self._stride = 1
        self._n = 0
        self._last_t = 0.0
        self._pending: tuple[float, Any, F64] | None = None
        self._next_depth_t = 0.0

    # --- setup of one session's space --------------------------------------------------------

    def _begin(self, label: str) -> None:
        if label in self.labels:
            return
        self.labels.append(label)
        self.rec.send_blueprint(self._blueprint(), make_active=True, make_default=True)

    def _blueprint(self) -> Any:
        """Per session a 3D view (the depth image in a 2D view below it), plots beside."""
        import rerun.blueprint as rrb

        columns = []
        for L in self.labels:
            eye = self._eyes.get(L)
            view3d = rrb.Spatial3DView(
                origin=f"/world/{L}",
                contents=["$origin/**", "- $origin/camera/image/depth"],
                name=f"{L}: 3D",
                eye_controls=(
                    rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=[0, 0, 1])
                    if eye is not None
                    else None
                ),
            )
            depth = rrb.Spatial2DView(origin=f"/world/{L}/camera/image", name=f"{L}: depth")
            columns.append(rrb.Vertical(view3d, depth, row_shares=[3, 1]))
        quantities = [("force_n", "contact force (N)"), ("theta_error_deg", "θ_error (deg)")]
        if "replan" in self.labels:
            quantities.append(("replan_latency_ms", "replanning latency (ms)"))
        plots = [rrb.TimeSeriesView(origin=f"/plots/{q}", name=name) for q, name in quantities]
        return rrb.Blueprint(
            rrb.Horizontal(*columns, rrb.Vertical(*plots), column_shares=[3] * len(columns) + [2]),
            collapse_panels=True,
        )

    def _set_eye(self, label: str, scene: Any) -> None:
        """A viewpoint beside the back, on the side away from the robot's base, a little
        above, so the arm, the planned path and its tool frames are all in sight."""
        cam = np.asarray(scene.T_world_camera[:3, 3], dtype=np.float64)
        base = np.asarray(scene.T_world_base[:3, 3], dtype=np.float64)
        target = np.asarray(scene.markers_world_m.mean(axis=0), dtype=np.float64)
        d = cam - target
        d[2] = 0.0
        side = np.cross([0.0, 0.0, 1.0], d)
        side /= max(float(np.linalg.norm(side)), 1e-9)
        if side @ (base - target) > 0:
            side = -side
        r = float(np.linalg.norm(d))
        eye = target + 1.5 * r * side + 1.3 * d + np.array([0.0, 0.0, 0.45])
        self._eyes[label] = (eye.tolist(), target.tolist())
        self.rec.send_blueprint(self._blueprint(), make_active=True, make_default=True)

    def _log_robot(self, label: str, T_world_base: F64, T_base_camera: F64) -> None:
        """The URDF under ``/world/L/robot``, its mount in the world, the camera frame."""
        from rerun.urdf import UrdfTree

        from ..robot import _shipped

        rr, rec = self.rr, self.rec
        tree = UrdfTree.from_file_path(
            str(_shipped("ur3e.urdf")),
            entity_path_prefix=f"world/{label}/robot",
            frame_prefix=f"{label}/",
            static_transform_entity_path=f"/world/{label}/tf_static",
        )
        tree.log_to_recording(rec)
        self._robot[label] = {j: tree.get_joint_by_name(j) for j in _JOINTS}
        # URDF root base_link in the world: base_link = base turned by π about z
        T_base_link = T_world_base @ _rot_z(math.pi)
        rec.log(
            f"world/{label}/mount",
            rr.Transform3D(
                translation=T_base_link[:3, 3],
                mat3x3=T_base_link[:3, :3],
                child_frame=f"{label}/base_link",
            ),
            static=True,
        )
        self._log_camera_frame(label, T_base_camera)

    def _log_camera_frame(self, label: str, T_base_camera: F64) -> None:
        rr = self.rr
        self.rec.log(
            f"world/{label}/camera",
            rr.Transform3D(
                translation=T_base_camera[:3, 3],
                mat3x3=T_base_camera[:3, :3],
                parent_frame=f"{label}/base",
                child_frame=f"{label}/camera",
            ),
            rr.TransformAxes3D(0.05),
            static=True,
        )

    def _log_pinhole(self, label: str, k: Intrinsics) -> None:
        rr = self.rr
        self.rec.log(
            f"world/{label}/camera/image",
            rr.Pinhole(
                focal_length=[k.fx, k.fy],
                principal_point=[k.ppx, k.ppy],
                width=k.width,
                height=k.height,
                camera_xyz=rr.ViewCoordinates.RDF,
                parent_frame=f"{label}/camera",
                child_frame=f"{label}/camera/image",
                image_plane_distance=0.1,
            ),
            static=True,
        )

    def _log_joints(self, label: str, q: F64, **time: Any) -> None:
        """Joint positions (rad), one row (6,) or columns (K, 6) with ``time`` columns."""
        rr = self.rr
        joints = self._robot[label]
        if q.ndim == 1:
            for j, name in enumerate(_JOINTS):
                self.rec.log(
                    f"world/{label}/robot/joints/{name}",
                    joints[name].compute_transform(float(q[j]), clamp=False),
                )
            return
        ((timeline, values),) = time.items()
        index = (
            rr.TimeColumn(timeline, sequence=values)
            if timeline == "waypoint"
            else rr.TimeColumn(timeline, duration=values)
        )
        for j, name in enumerate(_JOINTS):
            self.rec.send_columns(
                f"world/{label}/robot/joints/{name}",
                indexes=[index],
                columns=joints[name].compute_transform_columns(q[:, j], clamp=False),
            )

    # --- the capture and the plan --------------------------------------------------------------

    def log_depth(
        self,
        label: str,
        depth: NDArray[np.generic],
        k: Intrinsics,
        *,
        self_filtered: NDArray[np.bool_] | None = None,
        static: bool = True,
    ) -> None:
        """A depth frame: the image (raw units, ``meter`` from the depth scale) and its point
        cloud in ``L/camera`` (every ``cloud_step_px``-th row and column); with
        ``self_filtered`` (H, W) the pixels the self-filter drops, red."""
        rr = self.rr
        base = f"world/{label}/camera"
        img = np.asarray(depth)
        meter = 1.0 / k.depth_scale if img.dtype == np.uint16 else 1.0
        self.rec.log(
            f"{base}/image/depth",
            rr.DepthImage(img, meter=meter, colormap="turbo"),
            rr.CoordinateFrame(f"{label}/camera/image"),
            static=static,
        )
        pts, flat = geo.point_cloud(img, k, self.cloud_step_px)
        z = pts[:, 2]
        shade = np.clip((z - z.min()) / max(float(np.ptp(z)), 1e-6), 0, 1) if len(z) else z
        colors = np.column_stack([80 + 150 * (1 - shade), 80 + 150 * (1 - shade), 200 - 0 * shade])
        self.rec.log(
            f"{base}/points",
            rr.Points3D(pts, colors=colors.astype(np.uint8), radii=0.0015),
            rr.CoordinateFrame(f"{label}/camera"),
            static=static,
        )
        if self_filtered is not None:
            mask = np.asarray(self_filtered).reshape(-1)[flat]
            self.rec.log(
                f"{base}/self_filtered",
                rr.Points3D(pts[mask], colors=[230, 40, 40], radii=0.003),
                rr.CoordinateFrame(f"{label}/camera"),
                static=static,
            )

    def log_plan(
        self,
        plan: Any,
        *,
        joints: F64 | None = None,
        robot: Any = None,
        label: str = "plan",
        depth: NDArray[np.generic] | None = None,
        intrinsics: Intrinsics | None = None,
        T_world_base: F64 | None = None,
        T_base_camera: F64 | None = None,
    ) -> None:
        """A :class:`~backstroke.StrokePlan`: profile samples, fit and waypoints in the camera
        frame; in the robot frame (a ``robot``-frame plan) the path, the tool frames every
        10 mm and, with ``joints`` (N, 6), the arm at each waypoint on the ``waypoint``
        timeline. ``depth``/``intrinsics`` add the frame the plan was made on."""
        rr = self.rr
        self._begin(label)
        T_bc = plan.T_frame_camera if T_base_camera is None else T_base_camera
        if plan.frame == "robot" and label not in self._robot:
            self._log_robot(label, np.eye(4) if T_world_base is None else T_world_base, T_bc)
        elif plan.frame != "robot":
            # no robot frame: the camera is the world
            self.rec.log(
                f"world/{label}/camera",
                rr.Transform3D(child_frame=f"{label}/camera"),
                static=True,
            )
        if intrinsics is not None:
            self._log_pinhole(label, intrinsics)
            if depth is not None:
                self.log_depth(label, depth, intrinsics)
        log_fit(self.rec, label, plan, intrinsics)
        if plan.frame == "robot":
            log_path(self.rec, label, "plan", plan.poses)
        if joints is not None and plan.frame == "robot" and label in self._robot:
            q = np.asarray(joints, dtype=np.float64)
            self._log_joints(label, q, waypoint=np.arange(len(q)))
            tcp = robot.fk(q)[:, :3, 3] if robot is not None else np.asarray(plan.positions)
            self.rec.send_columns(
                f"world/{label}/plan/tcp",
                indexes=[rr.TimeColumn("waypoint", sequence=np.arange(len(q)))],
                columns=rr.Points3D.columns(positions=tcp).partition([1] * len(q)),
            )
            self.rec.log(
                f"world/{label}/plan/tcp",
                rr.CoordinateFrame(f"{label}/base"),
                rr.Points3D.from_fields(radii=0.006, colors=[255, 220, 0]),
                static=True,
            )

    # --- a simulated session -------------------------------------------------------------------

    def step_hook(self, label: str) -> Any:
        """``on_step(scene, data)`` for :func:`~backstroke.sim.session.run_session` and
        :func:`~backstroke.sim.replan_session.run_breathing_session`: the arm and the TCP at
        ``rate_hz`` of sim time, live."""
        self._begin(label)
        state = {"n": 0, "stride": 1, "ready": False}
        buf = self._buffers.setdefault(label, ([], [], []))
        batch = max(1, int(round(self.rate_hz)))  # one send per second of sim time

        def on_step(scene: Any, data: Any) -> None:
            if not state["ready"]:
                self._log_scene(label, scene)
                state["stride"] = geo.stride_for(self.rate_hz, scene.config.timestep_s)
                state["ready"] = True
            t = float(data.time)
            self._last_t = t
            n = state["n"]
            state["n"] = n + 1
            if n % state["stride"]:
                return
            buf[0].append(t)
            buf[1].append(scene.qpos(data))
            buf[2].append(np.array(data.site_xpos[scene.tcp_site], dtype=np.float64))
            if len(buf[0]) >= batch:
                self._flush(label)

        return on_step

    def _flush(self, label: str) -> None:
        """Sends the buffered arm poses and TCP positions of ``label`` as columns."""
        rr = self.rr
        buf = self._buffers.get(label)
        if not buf or not buf[0]:
            return
        t = np.asarray(buf[0])
        self._log_joints(label, np.asarray(buf[1]), sim_time=t)
        self.rec.send_columns(
            f"world/{label}/tcp",
            indexes=[rr.TimeColumn("sim_time", duration=t)],
            columns=rr.Points3D.columns(positions=np.asarray(buf[2])).partition([1] * len(t)),
        )
        for b in buf:
            b.clear()

    def _log_scene(self, label: str, scene: Any) -> None:
        """The robot, the camera, the mannequin's back and the markers of a session's scene."""
        rr = self.rr
        from ..sim.clearance import body_mesh_base

        self._log_robot(label, scene.T_world_base, scene.T_base_camera)
        self._log_pinhole(label, scene.intrinsics())
        self._set_eye(label, scene)
        v, f = body_mesh_base(scene)
        self.rec.log(
            f"world/{label}/body",
            rr.Mesh3D(vertex_positions=v, triangle_indices=f, albedo_factor=[225, 190, 160, 255]),
            rr.CoordinateFrame(f"{label}/base"),
            static=True,
        )
        self.rec.log(
            f"world/{label}/markers",
            rr.Points3D(scene.markers_world_m, colors=[20, 20, 20], radii=0.004),
            static=True,
        )
        self.rec.log(
            f"world/{label}/tcp",
            rr.Points3D.from_fields(colors=[_rgb(label)], radii=0.006),
            static=True,
        )

    def capture_hook(self) -> Any:
        """``on_capture(t_s, depth, q_rad)`` for the breathing loop: keeps the frame for
        :meth:`frame_hook`'s call that follows (which knows the self-filter)."""

        def on_capture(t_s: float, depth: Any, q: F64) -> None:
            if t_s + 1e-9 >= self._next_depth_t:
                self._pending = (t_s, depth, np.array(q, dtype=np.float64))
                self._next_depth_t = t_s + 1.0 / self.depth_hz

        return on_capture

    def frame_hook(self, label: str) -> Any:
        """``on_frame(result, replanner)`` for the breathing loop: latency, decision, the
        replanned remainder of the stroke, the fitted curve, and (at ``depth_hz``) the depth
        frame with the pixels the self-filter dropped."""
        rr = self.rr

        def on_frame(res: Any, replanner: Any) -> None:
            t = self._last_t
            self.rec.set_time("sim_time", duration=t)
            self.rec.log(f"plots/replan_latency_ms/{label}", rr.Scalars(res.latency_s * 1e3))
            self.rec.log(f"events/{label}", rr.TextLog(f"{res.kind}: {res.reason}".rstrip(": ")))
            if res.offset_m is not None:
                self.rec.log(f"plots/surface_offset_mm/{label}", rr.Scalars(res.offset_m * 1e3))
            if res.trajectory is not None:
                tr = res.trajectory
                i0 = tr.index(t)
                q = tr.q_rad[geo.every(len(tr) - i0, 25) + i0]
                pos = replanner.robot.fk(q)[:, :3, 3]
                self.rec.log(
                    f"world/{label}/plan/replanned",
                    rr.LineStrips3D([pos], colors=[40, 220, 255], radii=0.0015),
                    rr.CoordinateFrame(f"{label}/base"),
                )
            now_pts = replanner.waypoints_now_camera()
            if replanner.config.method == "surface" and now_pts is not None:
                # the reference surface plan where this frame placed it
                self.rec.log(
                    f"world/{label}/camera/fit_now",
                    rr.LineStrips3D([now_pts], colors=[40, 220, 255], radii=0.0015),
                    rr.CoordinateFrame(f"{label}/camera"),
                )
            elif res.coefficients is not None and replanner.plan is not None:
                s = np.asarray(replanner.plan.s_m)
                z = np.polyval(res.coefficients, s)
                k = replanner.intrinsics
                pts = geo.profile_points(s, z, replanner.start_px, replanner.end_px, k)
                self.rec.log(
                    f"world/{label}/camera/fit_now",
                    rr.LineStrips3D([pts], colors=[40, 220, 255], radii=0.0015),
                    rr.CoordinateFrame(f"{label}/camera"),
                )
            if self._pending is not None:
                _, depth, q_meas = self._pending
                self._pending = None
                sf = replanner._self_filter(q_meas)
                pts_all = geo.point_cloud(depth, replanner.intrinsics, 1)
                mask = np.zeros(depth.size, dtype=bool)
                mask[pts_all[1]] = sf.on_robot(pts_all[0])
                self.log_depth(
                    label,
                    depth,
                    replanner.intrinsics,
                    self_filtered=mask.reshape(depth.shape),
                    static=False,
                )

        return on_frame

    def log_session(
        self,
        label: str,
        result: Any,
        *,
        replanner: Any = None,
    ) -> None:
        """After a session (a :class:`~backstroke.sim.session.SessionResult`): the captured
        frame and the plan, the executed TCP path, the force at every step and θ_error at every
        measured stroke step, on ``sim_time``; for a breathing session the guide lines."""
        rr = self.rr
        self._begin(label)
        self._flush(label)
        if label not in self._robot:
            self._log_scene(label, result.scene)
        k = result.frame.intrinsics
        self.log_depth(label, result.frame.depth, k)
        log_fit(self.rec, label, result.plan, k)
        log_path(self.rec, label, "plan", result.plan.poses)
        log = result.log
        t = log.t_s
        idx = geo.every(len(t), 10)
        self.rec.log(
            f"world/{label}/executed",
            rr.LineStrips3D([log.tcp_m[idx]], colors=[_rgb(label)], radii=0.0015),
            static=True,
        )
        self.rec.send_columns(
            f"plots/force_n/{label}",
            indexes=[rr.TimeColumn("sim_time", duration=t)],
            columns=rr.Scalars.columns(scalars=log.force_n),
        )
        self.rec.log(
            f"plots/force_n/{label}",
            rr.SeriesLines(colors=[_rgb(label)], names=[label]),
            static=True,
        )
        from ..sim.evaluate import stroke_samples

        s = stroke_samples(result)
        self.rec.send_columns(
            f"plots/theta_error_deg/{label}",
            indexes=[rr.TimeColumn("sim_time", duration=s.t_s)],
            columns=rr.Scalars.columns(scalars=np.degrees(s.theta_rad)),
        )
        self.rec.log(
            f"plots/theta_error_deg/{label}",
            rr.SeriesPoints(colors=[_rgb(label)], names=[label], marker_sizes=[1.0]),
            static=True,
        )
        if replanner is not None and len(getattr(replanner, "_lines", [])) > 1:
            strips = []
            for ln in replanner._lines[1:]:
                s_line = np.asarray(replanner.plan.s_m)
                z = np.polyval(ln.reference, s_line)
                strips.append(geo.profile_points(s_line, z, ln.start_px, ln.end_px, k))
            self.rec.log(
                f"world/{label}/camera/fit_guides",
                rr.LineStrips3D(strips, colors=[160, 160, 160], radii=0.001),
                rr.CoordinateFrame(f"{label}/camera"),
                static=True,
            )

    def close(self) -> None:
        """Flushes everything to the sinks (the file is complete after this); again: nothing."""
        if self._closed:
            return
        self._closed = True
        for label in self._buffers:
            self._flush(label)
        self.rec.flush()
        self.rec.disconnect()


def _rot_z(a: float) -> F64:
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T
