"""UR arms from their URDF: forward and inverse kinematics of the TCP, joint paths for strokes.

The URDF is the one description of the arm (``models/ur3e.urdf`` for the UR3e). It is read with
yourdfpy; the six revolute joint origins between the ``base`` frame (as the UR controller
reports it) and the flange ``tool0`` go to the Rust core, which derives UR's DH lengths from
them and refuses a chain that is not UR-shaped. Another UR (UR5e, UR10e) works by loading its
URDF with :meth:`UrArm.from_urdf`.

Poses are (4, 4) or (N, 4, 4) TCP poses in the base frame (m); joints are (6,) or (N, 6) (rad),
base joint first. The TCP is ``T_flange_tcp`` (identity: the flange itself).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._arrays import float64_array
from .errors import InputError, KinematicsError
from .frames import MAX_TCP_OFFSET_M, check_rigid

__all__ = ["DEFAULT_MAX_STEP_RAD", "STROKE_SEED_RAD", "UR3E_URDF", "UR3e", "UrArm"]

#: The shipped UR3e model.
UR3E_URDF = "ur3e.urdf"

#: The UR3e's stroking configuration (rad): base turned towards +x of the base frame, upper
#: arm raised and forearm reaching forward-down, wrist 1 bringing the flange level and
#: pointing along +x, wrist 2 at −90°. The default seed of ``backstroke plan --ik``: it selects
#: the IK branch (shoulder, elbow up, wrist) of a person's back in front of the robot.
STROKE_SEED_RAD: tuple[float, float, float, float, float, float] = (
    2.28,
    -1.91,
    2.08,
    -0.58,
    0.75,
    -2.83,
)

#: Default bound on any joint's change between consecutive waypoints (rad).
DEFAULT_MAX_STEP_RAD = 0.1


def _shipped(name: str) -> Path:
    return Path(str(resources.files("backstroke") / "models" / name))


@dataclass(frozen=True)
class _Chain:
    names: tuple[str, ...]
    origins: NDArray[np.float64]
    axes: NDArray[np.float64]
    T_last_flange: NDArray[np.float64]
    lower_rad: NDArray[np.float64]
    upper_rad: NDArray[np.float64]
    velocity_rad_s: NDArray[np.float64]
    effort_nm: NDArray[np.float64]


def _origin(joint: Any) -> NDArray[np.float64]:
    return np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=np.float64)


def _read_chain(path: Path, base_link: str, flange_link: str) -> _Chain:
    import yourdfpy

    # yourdfpy logs a file it cannot parse at ERROR ("Start tag expected …", "Using different
    # parsing approach.") before raising: two stray lines on stderr above the refusal.
    log = logging.getLogger("yourdfpy")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read URDF {str(path)!r}: {e}") from None
    except Exception as e:  # lxml's parse errors
        raise InputError(f"cannot parse URDF {str(path)!r}: {type(e).__name__}: {e}") from None
    finally:
        log.setLevel(level)
    links = {link.name for link in urdf.robot.links}
    for which, name in (("base_link", base_link), ("flange_link", flange_link)):
        if name not in links:
            raise InputError(
                f"URDF {path.name}: no link {name!r} ({which}); links: {sorted(links)}"
            )
    parent_joint = {j.child: j for j in urdf.robot.joints}

    def to_root(link: str) -> list[Any]:
        chain: list[Any] = []
        while link in parent_joint:
            chain.append(parent_joint[link])
            link = parent_joint[link].parent
        return chain[::-1]

    up_base, down_flange = to_root(base_link), to_root(flange_link)
    common = 0
    while common < min(len(up_base), len(down_flange)) and up_base[common] is down_flange[common]:
        common += 1
    T_ancestor_base: NDArray[np.float64] = np.eye(4)
    for j in up_base[common:]:
        if j.type != "fixed":
            raise KinematicsError(
                f"URDF {path.name}: joint {j.name!r} ({j.type}) moves {base_link!r} "
                "relative to the arm"
            )
        T_ancestor_base = T_ancestor_base @ _origin(j)
    T_base_ancestor = np.asarray(np.linalg.inv(T_ancestor_base), dtype=np.float64)

    names: list[str] = []
    origins: list[NDArray[np.float64]] = []
    axes: list[NDArray[np.float64]] = []
    limits: list[tuple[float, float, float, float]] = []
    pending = T_base_ancestor
    for j in down_flange[common:]:
        if j.type == "fixed":
            pending = pending @ _origin(j)
            continue
        if j.type != "revolute":
            raise KinematicsError(
                f"URDF {path.name}: joint {j.name!r} is {j.type}; a UR arm has revolute joints only"
            )
        lim = j.limit
        if lim is None or lim.lower is None or lim.upper is None or lim.velocity is None:
            raise KinematicsError(
                f"URDF {path.name}: joint {j.name!r} has no position/velocity limits"
            )
        names.append(j.name)
        origins.append(pending @ _origin(j))
        # URDF's default axis is x; a UR arm's is z, so a missing axis is refused by the core.
        axes.append(np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=np.float64))
        effort = lim.effort if lim.effort is not None else np.nan
        limits.append((lim.lower, lim.upper, lim.velocity, effort))
        pending = np.eye(4)
    if len(names) != 6:
        raise KinematicsError(
            f"URDF {path.name}: {len(names)} revolute joints between {base_link!r} and "
            f"{flange_link!r} ({', '.join(names) or 'none'}); a UR arm has 6"
        )
    lim_arr = np.array(limits, dtype=np.float64)
    return _Chain(
        names=tuple(names),
        origins=np.ascontiguousarray(np.stack(origins)),
        axes=np.ascontiguousarray(np.stack(axes)),
        T_last_flange=np.ascontiguousarray(pending),
        lower_rad=np.ascontiguousarray(lim_arr[:, 0]),
        upper_rad=np.ascontiguousarray(lim_arr[:, 1]),
        velocity_rad_s=np.ascontiguousarray(lim_arr[:, 2]),
        effort_nm=np.ascontiguousarray(lim_arr[:, 3]),
    )


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


def _joints(name: str, q: ArrayLike) -> NDArray[np.float64]:
    arr = float64_array(q, f"{name} must be joint angles (6,) or (N, 6) in rad")
    if arr.shape[-1:] != (6,) or arr.ndim not in (1, 2):
        raise InputError(f"{name} must have shape (6,) or (N, 6), got {arr.shape}")
    return arr


def _poses(name: str, T: ArrayLike) -> NDArray[np.float64]:
    arr = float64_array(T, f"{name} must be poses (4, 4) or (N, 4, 4)")
    if arr.shape[-2:] != (4, 4) or arr.ndim not in (2, 3):
        raise InputError(f"{name} must have shape (4, 4) or (N, 4, 4), got {arr.shape}")
    return arr


def _per_joint(name: str, value: ArrayLike | float) -> NDArray[np.float64]:
    arr = float64_array(value, f"{name} must be numbers")
    if np.ndim(value) == 0:
        arr = np.full(6, float(arr.reshape(-1)[0]))
    if arr.shape != (6,):
        raise InputError(f"{name} must be one number or 6 (one per joint), got shape {arr.shape}")
    return np.ascontiguousarray(arr)


@dataclass(frozen=True)
class UrArm:
    """A UR arm loaded from its URDF, with a TCP. Build with :meth:`from_urdf` or :func:`UR3e`."""

    urdf_path: Path
    """The URDF the arm was read from."""
    joint_names: tuple[str, ...]
    """The six revolute joints, base first."""
    joint_limits_rad: NDArray[np.float64]
    """(6, 2) [lower, upper] position limits (rad)."""
    velocity_limits_rad_s: NDArray[np.float64]
    """(6,) speed limits (rad/s)."""
    effort_limits_nm: NDArray[np.float64]
    """(6,) torque limits (N·m)."""
    T_flange_tcp: NDArray[np.float64]
    """(4, 4) TCP pose in the flange (``tool0``) frame."""
    dh_m: tuple[float, float, float, float, float, float]
    """UR DH lengths (d1, a2, a3, d4, d5, d6) derived from the URDF (m)."""
    _chain: _Chain = field(repr=False)
    _kin: _core.UrKinematics = field(repr=False)

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        tcp: ArrayLike | None = None,
        *,
        base_link: str = "base",
        flange_link: str = "tool0",
    ) -> UrArm:
        """Reads a UR arm from ``path``. ``tcp``: ``T_flange_tcp`` (4, 4), default identity.
        ``base_link``/``flange_link``: the frames poses are expressed in / the flange.
        Raises :class:`InputError` for an unreadable file and :class:`KinematicsError` or
        :class:`InputError` for a model that is not a UR-shaped arm."""
        p = Path(path)
        if not p.is_file():
            raise InputError(f"URDF {str(p)!r} does not exist")
        chain = _read_chain(p, base_link, flange_link)
        return cls._build(p, chain, tcp)

    @classmethod
    def _build(cls, path: Path, chain: _Chain, tcp: ArrayLike | None) -> UrArm:
        T = np.eye(4) if tcp is None else check_rigid("tcp (T_flange_tcp)", tcp, MAX_TCP_OFFSET_M)
        kin = _core.UrKinematics(
            list(chain.names),
            chain.origins,
            chain.axes,
            chain.T_last_flange,
            chain.lower_rad,
            chain.upper_rad,
            chain.velocity_rad_s,
            np.ascontiguousarray(T),
        )
        return cls(
            urdf_path=path,
            joint_names=chain.names,
            joint_limits_rad=_readonly(np.stack([chain.lower_rad, chain.upper_rad], axis=1)),
            velocity_limits_rad_s=_readonly(chain.velocity_rad_s.copy()),
            effort_limits_nm=_readonly(chain.effort_nm.copy()),
            T_flange_tcp=_readonly(T),
            dh_m=kin.dh,
            _chain=chain,
            _kin=kin,
        )

    @property
    def lower_rad(self) -> NDArray[np.float64]:
        """(6,) lower position limits (rad): ``joint_limits_rad[:, 0]``."""
        return self.joint_limits_rad[:, 0]

    @property
    def upper_rad(self) -> NDArray[np.float64]:
        """(6,) upper position limits (rad): ``joint_limits_rad[:, 1]``."""
        return self.joint_limits_rad[:, 1]

    def with_tcp(self, tcp: ArrayLike | None) -> UrArm:
        """The same arm with another ``T_flange_tcp``."""
        return self._build(self.urdf_path, self._chain, tcp)

    def fk(self, q: ArrayLike) -> NDArray[np.float64]:
        """TCP pose(s) in the base frame: (6,) → (4, 4), (N, 6) → (N, 4, 4)."""
        arr = _joints("q", q)
        out = self._kin.fk(arr.reshape(-1, 6))
        return out[0] if arr.ndim == 1 else out

    def ik(self, T: ArrayLike) -> NDArray[np.float64]:
        """Every joint solution (k, 6) (rad, inside the limits, k ≤ 8) of one TCP pose (4, 4).
        Raises :class:`KinematicsError` when there is none (out of reach or limits)."""
        arr = _poses("T", T)
        if arr.ndim != 2:
            raise InputError(f"ik takes one pose (4, 4); use ik_all for {arr.shape}")
        q, counts = self._kin.ik(arr[None], True)
        return np.ascontiguousarray(q[0, : int(counts[0])])

    def ik_all(self, poses: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """All solutions of N poses: ((N, 8, 6) joints padded with NaN, (N,) solution counts,
        0 where a pose is unreachable)."""
        arr = _poses("poses", poses)
        return self._kin.ik(arr.reshape(-1, 4, 4), False)

    def ik_nearest(
        self, T: ArrayLike, seed: ArrayLike, *, weights: ArrayLike | float = 1.0
    ) -> NDArray[np.float64]:
        """The solution nearest ``seed`` in weighted joint distance Σ w_j (q_j − seed_j)²,
        with angles moved by ±2π where that is nearer and inside the limits.
        (4, 4) + (6,) → (6,); (N, 4, 4) + (6,) or (N, 6) → (N, 6)."""
        arr = _poses("T", T)
        s = _joints("seed", seed)
        w = _per_joint("weights", weights)
        out = self._kin.ik_nearest(arr.reshape(-1, 4, 4), s.reshape(-1, 6), w)
        return out[0] if arr.ndim == 2 else out

    def ik_path(
        self,
        poses: ArrayLike,
        seed: ArrayLike,
        *,
        max_step_rad: ArrayLike | float = DEFAULT_MAX_STEP_RAD,
        weights: ArrayLike | float = 1.0,
    ) -> NDArray[np.float64]:
        """A joint path (N, 6) through TCP poses (N, 4, 4), on the one IK branch whose first
        solution is nearest ``seed``: wrist and elbow never flip, and no joint moves more than
        ``max_step_rad`` (one number or (6,)) between consecutive waypoints. Raises
        :class:`KinematicsError` naming the first waypoint no branch gets past (``.waypoint``)."""
        arr = _poses("poses", poses)
        if arr.ndim != 3:
            raise InputError(f"poses must have shape (N, 4, 4), got {arr.shape}")
        s = _joints("seed", seed)
        if s.ndim != 1:
            raise InputError(f"seed must have shape (6,), got {s.shape}")
        return self._kin.ik_path(
            arr, s, _per_joint("max_step_rad", max_step_rad), _per_joint("weights", weights)
        )


def UR3e(tcp: ArrayLike | None = None) -> UrArm:  # noqa: N802 (the robot's name)
    """The UR3e from the shipped ``models/ur3e.urdf``; ``tcp`` is ``T_flange_tcp`` (4, 4)."""
    return UrArm.from_urdf(_shipped(UR3E_URDF), tcp)
