"""The simulated setup of the paper's experiment, assembled as one MuJoCo model.

Floor, a pedestal with the UR3e (loaded from the shipped URDF, the one description of the arm),
a hand-sized soft pad on the tool flange, a stool with the seated mannequin, the D435 near the
robot base looking at the back, and five marker sites 5 cm apart beside the spine.

The back is a MuJoCo height field (``hfield``), not a mesh: MuJoCo collides with the convex
hull of a mesh, which would fill the lumbar hollow, while a height field keeps the concave
shape for contact and rendering — and its elevation data can be rewritten while the
simulation runs (:meth:`Scene.update_back`), which is how a breathing back moves.

The pad sits on a compliant slide joint along the tool's z axis (a spring of
``pad_stiffness_n_per_m``): pressing it a few millimetres gives a gentle force of a few newtons.
Under the skin, optionally, soft tissue (``tissue_stiffness_n_per_m``, e.g. 3 N/mm) in series:
the back's height field hangs on a gravity-compensated slide along the back's normal. A 6-axis
force/torque sensor (``ft_force``/``ft_torque`` at the ``ft_mount`` site) sits between the
holder and the pad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..camera import Intrinsics, fov_intrinsics
from ..errors import InputError
from .back import BackSurface
from .mesh_back import MeshBack

__all__ = [
    "JOINT_NAMES",
    "TISSUE_N_PER_M",
    "Scene",
    "SceneConfig",
    "build_scene",
    "camera_intrinsics",
    "ur3e_urdf_path",
]

F64 = NDArray[np.float64]

JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: The soft tissue's stiffness of the force-control measurements (N/m): 3 N/mm.
TISSUE_N_PER_M = 3000.0
#: Collision bits: the back collides with the pad and the arm; the arm with the body only.
_PAD_BIT, _ARM_BIT = 1, 2


def camera_intrinsics(width_px: int, height_px: int, fovy_deg: float) -> Intrinsics:
    """Intrinsics of a MuJoCo camera rendered at width × height with vertical FOV ``fovy_deg``
    (:func:`backstroke.camera.fov_intrinsics`: square pixels, centred principal point)."""
    return fov_intrinsics(width_px, height_px, fovy_deg)


def ur3e_urdf_path() -> str:
    """Path of the shipped UR3e URDF."""
    return str(resources.files("backstroke") / "models" / "ur3e.urdf")


def _rot_to_quat(R: F64) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q.tolist()


def _camera_rotation(forward: F64) -> F64:
    """World ← camera (OpenCV: x right, y down, z forward) for an upright camera."""
    f = forward / np.linalg.norm(forward)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    return np.stack([r, np.cross(f, r), f], axis=1)


@dataclass(frozen=True)
class SceneConfig:
    """Layout of the simulated experiment. World frame: z up, metres, radians."""

    back: BackSurface | MeshBack = field(default_factory=BackSurface)
    """The mannequin, or a body mesh's back (:mod:`backstroke.sim.body_scene`)."""
    base_pos_m: tuple[float, float, float] = (0.0, 0.14, 0.78)
    """Position of the robot's mounting plate (top of the pedestal)."""
    base_yaw_rad: float = 0.0
    """Yaw of the robot's ``base`` frame (the frame the controller reports) about world z."""
    marker_u_m: float = 0.035
    """Lateral offset of the marker line from the spine (torso u)."""
    marker_top_v_m: float = 0.12
    """Height on the back (torso v) of the uppermost marker."""
    marker_spacing_m: float = 0.05
    """Spacing of the markers along the back; five of them span 20 cm, as in the paper."""
    n_markers: int = 5
    camera_distance_m: float = 0.52
    """Distance of the camera from the middle of the marker line, along its normal."""
    camera_drop_m: float = 0.0
    """How far the camera sits below the normal through the marker line (m)."""
    camera_side_m: float = 0.0
    """How far the camera sits to the side of that normal (m, horizontal, + to the camera's
    right), still looking at the middle of the marker line."""
    camera_roll_rad: float = 0.0
    """Rotation of the camera about its optical axis (rad; π/2: a portrait mount, π: upside
    down)."""
    camera_width_px: int = 848
    camera_height_px: int = 480
    camera_fovy_deg: float = 58.0
    pad_half_size_m: tuple[float, float, float] = (0.04, 0.05, 0.012)
    """Semi-axes of the ellipsoidal pad (x, y across the hand, z its thickness)."""
    pad_holder_m: float = 0.05
    """Length of the holder between the tool flange and the pad."""
    pad_stiffness_n_per_m: float = 500.0
    """Spring of the pad's compliant slide: 5 mm of compression ≈ 2.5 N."""
    pad_damping_n_s_per_m: float = 8.0
    pad_travel_m: float = 0.025
    """Compression travel of the pad before it bottoms out."""
    pad_friction: float = 0.3
    tissue_stiffness_n_per_m: float = 0.0
    """Soft tissue under the skin, in series with the pad: the skin sits on a gravity-compensated
    slide along the back's normal with this spring (:data:`TISSUE_N_PER_M`, 3 N/mm, in the
    force-control measurements and the plain demo). 0 (default): a rigid back. The slide moves
    the whole skin, so a camera sees the press: keep it 0 for replanning."""
    tissue_damping_ratio: float = 1.0
    tissue_mass_kg: float = 0.2
    """Moving mass of the skin and the tissue under the pad (kg)."""
    hfield_spacing_m: float = 0.01
    """Grid spacing of the back's height field (sag error ≈ spacing²/(8·radius): micrometres)."""
    hfield_headroom_m: float = 0.01
    """Elevation range kept free above and below the back for its motion (breathing)."""
    timestep_s: float = 0.002
    """500 Hz, the UR e-series control rate."""

    def __post_init__(self) -> None:
        if self.n_markers < 2:
            raise InputError(f"n_markers must be at least 2, got {self.n_markers}")
        for name in (
            "camera_distance_m",
            "pad_stiffness_n_per_m",
            "pad_travel_m",
            "hfield_spacing_m",
            "timestep_s",
            "marker_spacing_m",
            "tissue_mass_kg",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"SceneConfig.{name} must be finite and > 0, got {value!r}")
        if not (
            math.isfinite(self.tissue_stiffness_n_per_m) and self.tissue_stiffness_n_per_m >= 0
        ):
            raise InputError(
                "tissue_stiffness_n_per_m must be finite and >= 0, "
                f"got {self.tissue_stiffness_n_per_m}"
            )
        if not 0 < self.tissue_damping_ratio <= 5:
            raise InputError(
                f"tissue_damping_ratio must be in (0, 5], got {self.tissue_damping_ratio}"
            )
        for name in ("camera_drop_m", "camera_side_m", "camera_roll_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and abs(value) <= 10.0):
                raise InputError(f"SceneConfig.{name} must be finite and within ±10, got {value!r}")
        if not 10.0 <= self.camera_fovy_deg <= 120.0:
            raise InputError(f"camera_fovy_deg must be in [10, 120], got {self.camera_fovy_deg}")

    @property
    def marker_v_m(self) -> F64:
        """(n_markers,) torso heights of the markers, top first (m)."""
        return np.asarray(
            self.marker_top_v_m - self.marker_spacing_m * np.arange(self.n_markers),
            dtype=np.float64,
        )

    @property
    def tcp_offset_m(self) -> float:
        """Distance from the tool flange to the pad's face at rest, along tool z (m)."""
        return self.pad_holder_m + 2.0 * self.pad_half_size_m[2]

    @property
    def T_flange_tcp(self) -> F64:
        """(4, 4) the TCP (centre of the pad's face at rest) in the tool-flange frame."""
        T = np.eye(4)
        T[2, 3] = self.tcp_offset_m
        return T

    def intrinsics(self) -> Intrinsics:
        """The simulated D435's intrinsics."""
        return camera_intrinsics(self.camera_width_px, self.camera_height_px, self.camera_fovy_deg)

    def T_world_camera(self) -> F64:
        """(4, 4) the D435's optical frame (OpenCV axes) in the world frame, looking at the
        middle of the marker line along its normal, so the camera's view of the profile lies in
        the plane the planner fits (the method controls the tilt along the stroke only)."""
        back = self.back
        v_mid = float(self.marker_v_m.mean())
        p = back.point_m(np.array(self.marker_u_m), np.array(v_mid))
        n = back.normal(np.array(self.marker_u_m), np.array(v_mid))
        eye = p + self.camera_distance_m * n - np.array([0.0, 0.0, self.camera_drop_m])
        if self.camera_side_m:
            right = _camera_rotation(p - eye)[:, 0]
            eye = eye + self.camera_side_m * right
        c, s = math.cos(self.camera_roll_rad), math.sin(self.camera_roll_rad)
        roll = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        T = np.eye(4)
        T[:3, :3] = _camera_rotation(p - eye) @ roll
        T[:3, 3] = eye
        return T

    def T_world_base(self) -> F64:
        """(4, 4) the robot's ``base`` frame (as the UR controller reports it) in the world."""
        c, s = math.cos(self.base_yaw_rad), math.sin(self.base_yaw_rad)
        T = np.eye(4)
        T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        T[:3, 3] = self.base_pos_m
        return T


@dataclass
class Scene:
    """A compiled scene: the MuJoCo model plus what the pipeline and the evaluation need."""

    config: SceneConfig
    model: mujoco.MjModel
    back: BackSurface | MeshBack
    joint_qpos_adr: NDArray[np.int64]
    """(6,) qpos addresses of the arm's joints, in :data:`JOINT_NAMES` order."""
    joint_dof_adr: NDArray[np.int64]
    """(6,) dof addresses of the arm's joints."""
    actuator_ids: NDArray[np.int64]
    """(6,) torque actuators of the arm's joints."""
    pad_geom: int
    back_geom: int
    pad_dof: int
    """dof address of the pad's compliant slide."""
    tcp_site: int
    camera_id: int
    marker_sites: NDArray[np.int64]
    T_world_base: F64
    T_world_camera: F64
    """(4, 4) the camera's optical frame (OpenCV axes) in the world frame."""
    hfield_id: int
    hfield_h0_m: float
    """Height h of elevation 0 in the height field."""
    hfield_span_m: float
    """Height range of elevation 0…1."""
    torque_limits_nm: F64
    """(6,) joint torque limits from the URDF."""
    velocity_limits_rad_s: F64
    """(6,) joint velocity limits from the URDF."""
    person_geom: int = -1
    """The body mesh's visual geom (a :class:`MeshBack` person), −1 for the mannequin."""
    person_pos0_m: F64 | None = None
    """(3,) that geom's compiled position (MuJoCo recentres meshes), before any motion."""

    @property
    def T_base_camera(self) -> F64:
        """(4, 4) the true camera → robot base transform (T_robot_camera)."""
        return np.asarray(np.linalg.inv(self.T_world_base) @ self.T_world_camera, dtype=np.float64)

    @property
    def markers_world_m(self) -> F64:
        """(n, 3) marker positions, world frame, top first."""
        return np.asarray(self.model.site_pos[self.marker_sites], dtype=np.float64).copy()

    def intrinsics(self) -> Intrinsics:
        return self.config.intrinsics()

    def elevation(self, t_s: float = 0.0) -> F64:
        """(nrow, ncol) normalised height-field elevation of the back at sim time ``t_s``."""
        us, vs = self.back.grid(self.config.hfield_spacing_m)
        uu, vv = np.meshgrid(us, vs)
        e = (self.back.height_m(uu, vv, t_s) - self.hfield_h0_m) / self.hfield_span_m
        if e.min() < 0.0 or e.max() > 1.0:
            raise InputError(
                "the back moved beyond the height field's headroom "
                f"({self.config.hfield_headroom_m * 1000:.0f} mm); raise hfield_headroom_m"
            )
        return np.asarray(e, dtype=np.float64)

    def update_back(self, t_s: float, context: mujoco.MjrContext | None = None) -> None:
        """Rewrites the back's height field for sim time ``t_s`` (a moving back); uploads it to
        a renderer's GPU context when given so depth frames see the new shape."""
        adr = self.model.hfield_adr[self.hfield_id]
        n = self.model.hfield_nrow[self.hfield_id] * self.model.hfield_ncol[self.hfield_id]
        self.model.hfield_data[adr : adr + n] = self.elevation(t_s).ravel()
        if isinstance(self.back, MeshBack) and self.person_pos0_m is not None:
            # the rest of the person moves with the back
            self.model.geom_pos[self.person_geom] = self.person_pos0_m + self.back.rigid_offset_m(
                t_s
            )
        if context is not None:
            mujoco.mjr_uploadHField(self.model, context, self.hfield_id)

    def tcp_pose(self, data: mujoco.MjData) -> F64:
        """(4, 4) the TCP site (pad face at rest, moving with the flange) in the world."""
        T = np.eye(4)
        T[:3, :3] = data.site_xmat[self.tcp_site].reshape(3, 3)
        T[:3, 3] = data.site_xpos[self.tcp_site]
        return T

    def pad_face_world(self, data: mujoco.MjData) -> F64:
        """(3,) centre of the pad's face now (the slide's compression included), world (m)."""
        g = self.pad_geom
        R = data.geom_xmat[g].reshape(3, 3)
        return np.asarray(
            data.geom_xpos[g] + R[:, 2] * self.config.pad_half_size_m[2], dtype=np.float64
        )

    def qpos(self, data: mujoco.MjData) -> F64:
        return np.asarray(data.qpos[self.joint_qpos_adr], dtype=np.float64).copy()

    def qvel(self, data: mujoco.MjData) -> F64:
        return np.asarray(data.qvel[self.joint_dof_adr], dtype=np.float64).copy()

    def set_joints(self, data: mujoco.MjData, q: F64) -> None:
        """Places the arm at ``q`` (rad) at rest and recomputes the kinematics."""
        data.qpos[self.joint_qpos_adr] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, data)


def _setup_robot(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    """Mounts the arm the URDF brought in (the spec was loaded from it) and adds actuators."""
    # The URDF's own compiler options drop visual-only geoms (it keeps the collision shapes,
    # which equal the visual ones); the rest of the scene has visual-only geoms to keep.
    spec.compiler.discardvisual = False
    for g in spec.geoms:
        g.contype, g.conaffinity = _ARM_BIT, 0
        g.rgba = [0.75, 0.78, 0.82, 1.0]
    for j in spec.joints:
        # reflected rotor inertia of the harmonic drives, and a little joint friction
        j.armature = 0.05 if j.name in JOINT_NAMES[:3] else 0.02
        j.damping = [0.5, 0.0, 0.0]
    # `base` is the URDF's base_link turned by π about z: turn the mounting plate back.
    mount = spec.body("base_link")
    mount.pos = list(cfg.base_pos_m)
    mount.quat = _rot_to_quat(cfg.T_world_base()[:3, :3] @ np.diag([-1.0, -1.0, 1.0]))
    for name in JOINT_NAMES:
        act = spec.add_actuator()
        act.name = name
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT


def _add_pad(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    tool = spec.body("tool0")
    site = tool.add_site()
    site.name = "tcp"
    site.pos = [0.0, 0.0, cfg.tcp_offset_m]
    site.size = [0.004, 0.004, 0.004]
    site.group = 4
    holder = tool.add_geom()
    holder.name = "pad_holder"
    holder.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    holder.size = [0.025, cfg.pad_holder_m / 2, 0]
    holder.pos = [0.0, 0.0, cfg.pad_holder_m / 2]
    holder.contype, holder.conaffinity = _ARM_BIT, 0
    holder.mass = 0.15
    holder.rgba = [0.3, 0.3, 0.35, 1.0]
    pad = tool.add_body()
    pad.name = "pad"
    pad.pos = [0.0, 0.0, cfg.pad_holder_m]
    slide = pad.add_joint()
    slide.name = "pad_slide"
    slide.type = mujoco.mjtJoint.mjJNT_SLIDE
    slide.axis = [0.0, 0.0, -1.0]  # positive = compressed towards the flange
    slide.stiffness = [cfg.pad_stiffness_n_per_m, 0, 0]
    slide.damping = [cfg.pad_damping_n_s_per_m, 0.0, 0.0]
    slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    slide.range = [-0.002, cfg.pad_travel_m]
    slide.armature = 0.01
    mount = pad.add_site()  # the 6-axis F/T sensor between the holder and the pad
    mount.name = "ft_mount"
    mount.size = [0.003, 0.003, 0.003]
    mount.group = 4
    for kind, name in (
        (mujoco.mjtSensor.mjSENS_FORCE, "ft_force"),
        (mujoco.mjtSensor.mjSENS_TORQUE, "ft_torque"),
    ):
        sensor = spec.add_sensor()
        sensor.name = name
        sensor.type = kind
        sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
        sensor.objname = "ft_mount"
    geom = pad.add_geom()
    geom.name = "pad"
    geom.type = mujoco.mjtGeom.mjGEOM_ELLIPSOID
    geom.size = list(cfg.pad_half_size_m)
    geom.pos = [0.0, 0.0, cfg.pad_half_size_m[2]]
    geom.mass = 0.05
    geom.contype, geom.conaffinity = _PAD_BIT, 0
    geom.condim = 3
    geom.friction = [cfg.pad_friction, 0.005, 0.0001]
    geom.solref = [0.01, 1.0]
    # detect contacts 3 mm early (active only when touching): without it a contact that
    # appears already penetrating at a height-field cell edge gives a one-step force spike
    geom.margin = 0.003
    geom.gap = 0.003
    geom.rgba = [0.95, 0.75, 0.6, 1.0]


def _add_mannequin(spec: mujoco.MjSpec, cfg: SceneConfig) -> tuple[float, float]:
    back = cfg.back
    us, vs = back.grid(cfg.hfield_spacing_m)
    uu, vv = np.meshgrid(us, vs)
    h = back.static_height_m(uu, vv)
    h0 = float(h.min()) - cfg.hfield_headroom_m
    span = float(h.max()) + cfg.hfield_headroom_m - h0
    hf = spec.add_hfield()
    hf.name = "back"
    hf.nrow, hf.ncol = len(vs), len(us)
    base_m = 0.06
    hf.size = [back.half_width_m, back.half_height_m, span, base_m]
    hf.userdata = ((h - h0) / span).ravel().tolist()  # rescaled by the compiler; rewritten after
    torso = spec.worldbody.add_body()
    torso.name = "torso"
    torso.pos = list(back.origin_m)
    torso.quat = _rot_to_quat(back.rotation)
    g = _skin(torso, cfg).add_geom()
    g.name = "back"
    g.type = mujoco.mjtGeom.mjGEOM_HFIELD
    g.hfieldname = "back"
    g.pos = [0.0, 0.0, h0]
    g.contype, g.conaffinity = 0, _PAD_BIT | _ARM_BIT
    g.friction = [cfg.pad_friction, 0.005, 0.0001]
    g.rgba = [0.55, 0.62, 0.78, 1.0]  # patient wear
    body_rgba = [0.55, 0.62, 0.78, 1.0]
    if isinstance(back, MeshBack):
        _add_body_mesh(spec, back, body_rgba)
    else:
        _add_mannequin_body(spec, back, torso, h0, base_m, body_rgba)
    for i, v in enumerate(cfg.marker_v_m):
        p = back.point_m(np.array(cfg.marker_u_m), np.array(v))
        s = spec.worldbody.add_site()
        s.name = f"marker{i}"
        s.pos = p.tolist()
        s.size = [0.006, 0.006, 0.006]
        s.rgba = [1.0, 0.2, 0.1, 1.0]
    return h0, span


def _add_body_mesh(spec: mujoco.MjSpec, back: MeshBack, rgba: list[float]) -> None:
    """The body as a visual mesh without the back under the height field (no MuJoCo
    collisions: the height field takes the contact, the clearance check the rest; it moves
    with a person's motion in :meth:`Scene.update_back`), and a stool under a seated body."""
    mesh = spec.add_mesh()
    mesh.name = "person"
    mesh.uservert = back.body.vertices_m.astype(np.float32).ravel().tolist()
    mesh.userface = back.visual_faces().astype(np.int32).ravel().tolist()
    g = spec.worldbody.add_geom()
    g.name = "person"
    g.type = mujoco.mjtGeom.mjGEOM_MESH
    g.meshname = "person"
    g.contype, g.conaffinity, g.rgba = 0, 0, rgba
    if back.body.phenotype and back.body.phenotype.get("posture") in ("seated", "slouched"):
        v = back.body.vertices_m
        n_h = back.rotation[:2, 2] / max(float(np.linalg.norm(back.rotation[:2, 2])), 1e-9)
        behind = (v[:, :2] - np.asarray(back.origin_m[:2])) @ n_h > -0.25
        low = v[behind & (v[:, 2] > v[:, 2].min() + 0.25)]
        if len(low):
            seat_top = float(low[:, 2].min())
            seat_xy = np.asarray(back.origin_m[:2]) - 0.12 * n_h
            for name, size, pos in (
                ("seat", [0.2, 0.2, 0.025], [*seat_xy, seat_top - 0.025]),
                (
                    "stool_leg",
                    [0.03, 0.03, (seat_top - 0.05) / 2],
                    [*seat_xy, (seat_top - 0.05) / 2],
                ),
            ):
                geom = spec.worldbody.add_geom()
                geom.name = name
                geom.type = mujoco.mjtGeom.mjGEOM_BOX
                geom.size = size
                geom.pos = pos
                geom.contype, geom.conaffinity = 0, _ARM_BIT
                geom.rgba = [0.45, 0.35, 0.25, 1.0]


def _add_mannequin_body(
    spec: mujoco.MjSpec,
    back: BackSurface,
    torso: mujoco.MjsBody,
    h0: float,
    base_m: float,
    body_rgba: list[float],
) -> None:
    """The mannequin's trunk, head, stool and thighs as simple shapes."""
    core = torso.add_geom()  # the rest of the trunk, inside the skin
    core.type = mujoco.mjtGeom.mjGEOM_BOX
    core.size = [back.half_width_m, back.half_height_m, 0.1]
    core.pos = [0.0, 0.0, h0 - base_m - 0.1]
    core.contype, core.conaffinity, core.rgba = 0, _ARM_BIT, body_rgba
    head = torso.add_geom()
    head.type = mujoco.mjtGeom.mjGEOM_SPHERE
    head.size = [0.1, 0, 0]
    head.pos = [0.0, back.half_height_m + 0.16, -0.07]
    head.contype, head.conaffinity, head.rgba = 0, _ARM_BIT, [0.85, 0.75, 0.65, 1.0]
    # a stool under the mannequin; thighs forward, away from the robot
    seat_top = back.origin_m[2] - back.half_height_m * math.cos(back.lean_rad) - 0.03
    n_h = back.rotation[:2, 2] / max(float(np.linalg.norm(back.rotation[:2, 2])), 1e-9)
    seat_xy = np.asarray(back.origin_m[:2]) - 0.12 * n_h
    for name, size, pos in (
        ("seat", [0.2, 0.2, 0.025], [*seat_xy, seat_top - 0.025]),
        ("stool_leg", [0.03, 0.03, (seat_top - 0.05) / 2], [*seat_xy, (seat_top - 0.05) / 2]),
        ("thighs", [0.18, 0.16, 0.07], [*(seat_xy - 0.12 * n_h), seat_top + 0.07]),
    ):
        geom = spec.worldbody.add_geom()
        geom.name = name
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = size
        geom.pos = pos
        geom.contype, geom.conaffinity = 0, _ARM_BIT
        geom.rgba = [0.45, 0.35, 0.25, 1.0] if name != "thighs" else body_rgba


def _skin(torso: mujoco.MjsBody, cfg: SceneConfig) -> mujoco.MjsBody:
    """The body the back's surface hangs on: the torso itself for a rigid back, else a
    gravity-compensated skin on a slide along the torso's z (the back's outward normal) with
    the tissue's spring and damping."""
    k = cfg.tissue_stiffness_n_per_m
    if k == 0:
        return torso
    skin = torso.add_body()
    skin.name = "skin"
    skin.mass = cfg.tissue_mass_kg
    skin.inertia = [1e-3, 1e-3, 1e-3]
    skin.explicitinertial = True
    skin.gravcomp = 1.0
    slide = skin.add_joint()
    slide.name = "tissue"
    slide.type = mujoco.mjtJoint.mjJNT_SLIDE
    slide.axis = [0.0, 0.0, 1.0]
    slide.stiffness = [k, 0, 0]
    slide.damping = [2.0 * cfg.tissue_damping_ratio * math.sqrt(k * cfg.tissue_mass_kg), 0, 0]
    slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    slide.range = [-0.02, 0.005]
    return skin


def _add_world(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    spec.option.timestep = cfg.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.global_.offwidth = max(cfg.camera_width_px, 1280)
    spec.visual.global_.offheight = max(cfg.camera_height_px, 720)
    spec.visual.map.znear = 0.01  # × extent: 2 cm near plane
    spec.visual.map.zfar = 20.0
    spec.stat.extent = 2.0
    spec.stat.center = [0.2, 0.0, 0.8]
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [3.0, 3.0, 0.1]
    floor.contype, floor.conaffinity = 0, 0
    floor.rgba = [0.8, 0.8, 0.78, 1.0]
    ped = spec.worldbody.add_geom()
    ped.name = "pedestal"
    ped.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    ped.size = [0.09, cfg.base_pos_m[2] / 2, 0]
    ped.pos = [cfg.base_pos_m[0], cfg.base_pos_m[1], cfg.base_pos_m[2] / 2]
    ped.contype, ped.conaffinity = 0, 0
    ped.rgba = [0.35, 0.35, 0.38, 1.0]
    for pos, diffuse in (([0.2, 0.0, 2.5], 0.6), ([-1.0, 1.0, 2.0], 0.3)):
        light = spec.worldbody.add_light()
        light.pos = pos
        light.dir = (-np.asarray(pos) / np.linalg.norm(pos)).tolist()
        light.diffuse = [diffuse] * 3
    T = cfg.T_world_camera()
    cam = spec.worldbody.add_camera()
    cam.name = "d435"
    cam.pos = T[:3, 3].tolist()
    cam.quat = _rot_to_quat(T[:3, :3] @ np.diag([1.0, -1.0, -1.0]))  # MuJoCo: looks along −z
    cam.fovy = cfg.camera_fovy_deg
    body = spec.worldbody.add_geom()  # the D435's housing, behind the lens
    body.name = "d435_housing"
    body.type = mujoco.mjtGeom.mjGEOM_BOX
    body.size = [0.045, 0.0125, 0.0125]
    body.pos = (T[:3, 3] - 0.015 * T[:3, 2]).tolist()
    body.quat = _rot_to_quat(T[:3, :3] @ np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]))
    body.contype, body.conaffinity, body.rgba = 0, _ARM_BIT, [0.15, 0.15, 0.15, 1.0]
    cam2 = spec.worldbody.add_camera()  # an overview for videos
    cam2.name = "overview"
    cam2.pos = [-0.55, -0.9, 1.45]
    look = np.asarray(cfg.back.origin_m) - np.asarray(cam2.pos)
    R = _camera_rotation(look)
    cam2.quat = _rot_to_quat(R @ np.diag([1.0, -1.0, -1.0]))
    cam2.fovy = 50.0


def build_scene(config: SceneConfig | None = None) -> Scene:
    """Compiles the scene. Raises :class:`InputError` for an inconsistent layout."""
    cfg = config or SceneConfig()
    spec = mujoco.MjSpec.from_file(ur3e_urdf_path())
    spec.modelname = "backstroke"
    _setup_robot(spec, cfg)  # before anything else is added: it recolours every geom
    _add_world(spec, cfg)
    h0, span = _add_mannequin(spec, cfg)
    _add_pad(spec, cfg)
    try:
        model = spec.compile()
    except ValueError as e:
        raise InputError(f"the MuJoCo scene does not compile: {e}") from None
    # the force limits from the URDF become the actuators' force ranges
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    aids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES]
    torque, velocity = _urdf_limits()
    for a, t in zip(aids, torque, strict=True):
        model.actuator_forcelimited[a] = 1
        model.actuator_forcerange[a] = [-t, t]
    hid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, "back")
    scene = Scene(
        config=cfg,
        model=model,
        back=cfg.back,
        joint_qpos_adr=np.array([model.jnt_qposadr[j] for j in jids], dtype=np.int64),
        joint_dof_adr=np.array([model.jnt_dofadr[j] for j in jids], dtype=np.int64),
        actuator_ids=np.array(aids, dtype=np.int64),
        pad_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pad"),
        back_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "back"),
        pad_dof=int(
            model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "pad_slide")]
        ),
        tcp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp"),
        camera_id=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "d435"),
        marker_sites=np.array(
            [
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"marker{i}")
                for i in range(cfg.n_markers)
            ],
            dtype=np.int64,
        ),
        T_world_base=cfg.T_world_base(),
        T_world_camera=cfg.T_world_camera(),
        hfield_id=hid,
        hfield_h0_m=h0,
        hfield_span_m=span,
        torque_limits_nm=np.asarray(torque, dtype=np.float64),
        velocity_limits_rad_s=np.asarray(velocity, dtype=np.float64),
    )
    if isinstance(cfg.back, MeshBack):
        scene.person_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "person")
        scene.person_pos0_m = np.asarray(model.geom_pos[scene.person_geom], dtype=np.float64).copy()
    scene.update_back(0.0)  # the compiler rescaled the elevation: write the true one
    return scene


def _urdf_limits() -> tuple[list[float], list[float]]:
    """(torque N·m, velocity rad/s) per joint, read from the shipped URDF."""
    import xml.etree.ElementTree as ET

    root = ET.parse(ur3e_urdf_path()).getroot()
    limits = {}
    for joint in root.iter("joint"):
        lim = joint.find("limit")
        if lim is not None:
            limits[joint.get("name")] = (
                float(lim.get("effort", "nan")),
                float(lim.get("velocity", "nan")),
            )
    missing = [n for n in JOINT_NAMES if n not in limits]
    if missing:
        raise InputError(f"the UR3e URDF has no <limit> for {missing}")
    return [limits[n][0] for n in JOINT_NAMES], [limits[n][1] for n in JOINT_NAMES]
