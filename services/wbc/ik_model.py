"""The IK model: the RB-Y1M MJCF edited with ``mujoco.MjSpec`` into exactly what the QP optimises.

- planar base ``base_x``, ``base_y`` (slides, odometry frame) and ``base_yaw`` (``common.robot_model``);
- torso (6) and two arms (7 each); the wheels and fingers are removed, the neck joints are removed (the neck
  has its own look-at controller, ``services.wbc.neck``), so the head is welded to the torso at zero neck angles;
- TCP sites ``tcp_left``/``tcp_right`` and the ``head`` site (``common.robot_model.add_frame_sites``);
- every mesh and visual geom dropped; the capsule/box proxies of ``services.wbc.collision_proxies`` added with
  a shared contype/conaffinity bit so mink keeps their pairs.

``nv`` = 3 + 6 + 14 = 23. Index arrays are in ``common.robot_model.BODY_JOINTS`` order (torso, left, right).
With ``keep_neck=True`` (the WBC's head-task mode, ``WbcConfig.head_task``) the neck joints stay (nv = 25,
``neck_qadr``/``neck_dofadr`` set): the head frame then moves with them, and the controller either freezes them
(look-at mode) or solves for them (6-DoF head tracking).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from common.errors import ModelError, options
from common.robot_model import (
    BODY_JOINTS,
    HEAD,
    HEAD_SITE,
    PLANAR_BASE,
    TCP_LEFT_SITE,
    TCP_RIGHT_SITE,
    NameMap,
    add_frame_sites,
    load_spec,
    make_planar_base,
)
from services.wbc.collision_proxies import (
    PAIRS,
    PROXIES,
    PROXY_COLLISION_BIT,
    Proxy,
    geom_name,
)

I64 = NDArray[np.int64]
F64 = NDArray[np.float64]

_GEOM_TYPES = {
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


@dataclass(frozen=True)
class NeckGeometry:
    """Pan-tilt neck as found in the MJCF: ``head_0`` turns about z of the neck-pan body, then ``head_1``
    about y of the neck-tilt body, both axes through the same point, so the head position does not depend
    on the neck angles. ``range`` is the model's joint range per joint (rad)."""

    pan_body: str
    tilt_body: str
    range: F64  # (2, 2): [[head_0 lo, hi], [head_1 lo, hi]]


@dataclass(frozen=True)
class IkModel:
    """The compiled IK model plus every index the controller needs (read-only)."""

    model: mujoco.MjModel
    names: NameMap
    base_qadr: I64  # (3,) x, y, yaw
    base_dofadr: I64  # (3,)
    body_qadr: I64  # (20,) BODY_JOINTS order
    body_dofadr: I64  # (20,)
    body_lower: F64  # (20,) rad
    body_upper: F64  # (20,) rad
    base_body_id: int
    torso_body_id: int
    neck: NeckGeometry
    pan_body_id: int
    proxy_groups: dict[str, list[str]] = field(default_factory=dict)
    neck_qadr: I64 | None = None  # (2,) head_0, head_1 when the neck joints are kept
    neck_dofadr: I64 | None = None
    R_pan_zero: F64 | None = None  # (3, 3) pan body in its parent at zero neck angles (kept neck only)
    pan_parent_id: int = 0

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    def dof_of(self, joint: str) -> int:
        """Tangent index of one of BODY_JOINTS or PLANAR_BASE."""
        if joint in PLANAR_BASE:
            return int(self.base_dofadr[PLANAR_BASE.index(joint)])
        if joint not in BODY_JOINTS:
            raise ModelError(f"joint {joint!r} is not in the IK model; valid: {options(PLANAR_BASE + BODY_JOINTS)}")
        return int(self.body_dofadr[BODY_JOINTS.index(joint)])

    def collision_pairs(self) -> list[tuple[list[str], list[str]]]:
        """Geom-name groups for ``mink.CollisionAvoidanceLimit``."""
        return [(self.proxy_groups[a], self.proxy_groups[b]) for a, b in PAIRS]

    def q_from(self, base_xyyaw: F64, body_q: F64, neck_q: F64 | None = None) -> F64:
        """Full IK configuration from the base pose (x, y, yaw), the body joints (BODY_JOINTS order) and, in a
        model with the neck, the neck angles (default zero)."""
        q = np.zeros(self.nq)
        q[self.base_qadr] = base_xyyaw
        q[self.body_qadr] = body_q
        if self.neck_qadr is not None and neck_q is not None:
            q[self.neck_qadr] = neck_q
        return q

    def pan_frame(self, data: mujoco.MjData) -> F64:
        """World orientation of the neck-pan body at zero neck angles (what the look-at controller turns)."""
        if self.R_pan_zero is None:
            return data.xmat[self.pan_body_id].reshape(3, 3)
        return data.xmat[self.pan_parent_id].reshape(3, 3) @ self.R_pan_zero


def _neck_geometry(spec: mujoco.MjSpec, nm: NameMap) -> NeckGeometry:
    """Read and check the neck kinematics the look-at controller relies on (before the joints go)."""
    pan = spec.joint(nm.joint(HEAD[0]))
    tilt = spec.joint(nm.joint(HEAD[1]))
    if pan is None or tilt is None:
        raise ModelError(f"neck joints {nm.joint(HEAD[0])!r}/{nm.joint(HEAD[1])!r} not found")
    pan_body = pan.parent
    tilt_body = tilt.parent
    problems = []
    if not np.allclose(pan.axis / np.linalg.norm(pan.axis), (0, 0, 1), atol=1e-6):
        problems.append(f"head_0 axis {pan.axis} is not z")
    if not np.allclose(tilt.axis / np.linalg.norm(tilt.axis), (0, 1, 0), atol=1e-6):
        problems.append(f"head_1 axis {tilt.axis} is not y")
    if np.linalg.norm(pan.pos) > 1e-9 or np.linalg.norm(tilt.pos) > 1e-9:
        problems.append("neck joints are not at their bodies' origins")
    if tilt_body.parent.name != pan_body.name:
        problems.append(f"tilt body {tilt_body.name!r} is not a child of pan body {pan_body.name!r}")
    if np.linalg.norm(tilt_body.pos) > 1e-9 or not np.allclose(tilt_body.quat, (1, 0, 0, 0), atol=1e-9):
        problems.append(f"tilt body {tilt_body.name!r} is offset from the pan body")
    if tilt_body.name != nm.head_body:
        problems.append(f"head body {nm.head_body!r} is not the neck-tilt body {tilt_body.name!r}")
    if problems:
        raise ModelError("neck kinematics differ from the pan-tilt layout the WBC assumes: " + "; ".join(problems))
    rng = np.array([pan.range, tilt.range], dtype=np.float64)
    return NeckGeometry(pan_body=pan_body.name, tilt_body=tilt_body.name, range=rng)


def _strip(spec: mujoco.MjSpec, nm: NameMap, keep_neck: bool = False) -> None:
    """Remove everything the QP does not need: actuators, equalities, geoms, assets, wheels, fingers, neck."""
    for group in (spec.actuators, spec.sensors, spec.equalities, spec.excludes, spec.pairs, spec.keys):
        for el in list(group):
            spec.delete(el)
    for g in list(spec.geoms):
        spec.delete(g)
    for group in (spec.meshes, spec.materials, spec.textures, spec.hfields):
        for el in list(group):
            spec.delete(el)
    for el in list(spec.lights) + list(spec.cameras):
        spec.delete(el)
    for jname in (*nm.wheels, *nm.left_fingers, *nm.right_fingers):
        j = spec.joint(jname)
        if j is None:
            raise ModelError(f"joint {jname!r} not found in the MJCF")
        body = j.parent
        spec.delete(body)
    if not keep_neck:
        for ours in HEAD:
            spec.delete(spec.joint(nm.joint(ours)))


def _add_proxies(spec: mujoco.MjSpec) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {"body": [], "left_arm": [], "right_arm": []}
    for p in PROXIES:
        _add_proxy(spec, p)
        groups[p.group].append(geom_name(p))
    return groups


def _add_proxy(spec: mujoco.MjSpec, p: Proxy) -> None:
    body = spec.body(p.body)
    if body is None:
        raise ModelError(f"collision proxy {p.name!r}: body {p.body!r} not found in the MJCF")
    g = body.add_geom()
    g.name = geom_name(p)
    g.type = _GEOM_TYPES[p.kind]
    size = np.zeros(3)
    size[: len(p.size)] = p.size
    g.size = size
    g.pos = np.array(p.pos)
    g.quat = np.array(p.quat)
    g.contype = PROXY_COLLISION_BIT
    g.conaffinity = PROXY_COLLISION_BIT
    g.group = 4
    g.mass = 0.0
    g.density = 0.0


def build_ik_model(mjcf: str | None = None, keep_neck: bool = False) -> IkModel:
    """Load the MJCF (``common.robot_model.resolve_mjcf``) and build the IK model (with the neck joints when
    ``keep_neck``)."""
    spec, nm = load_spec(mjcf)
    neck = _neck_geometry(spec, nm)
    make_planar_base(spec, nm)
    add_frame_sites(spec, nm)
    _strip(spec, nm, keep_neck)
    groups = _add_proxies(spec)
    try:
        model = spec.compile()
    except Exception as e:
        raise ModelError(f"cannot compile the IK model: {e}") from e
    return index_model(model, nm, neck, groups)


def index_model(model: mujoco.MjModel, nm: NameMap, neck: NeckGeometry, groups: dict[str, list[str]]) -> IkModel:
    def jid(name: str) -> int:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if i < 0:
            raise ModelError(f"IK model lacks joint {name!r}")
        return i

    base_ids = [jid(n) for n in PLANAR_BASE]
    body_ids = [jid(nm.joint(n)) for n in BODY_JOINTS]
    neck_ids = [i for i in (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, nm.joint(n)) for n in HEAD) if i >= 0]
    if model.nv != len(base_ids) + len(body_ids) + len(neck_ids):
        extra = sorted({model.joint(i).name for i in range(model.njnt)} - set(PLANAR_BASE) - set(nm.joints.values()))
        raise ModelError(f"IK model has unexpected joints {extra}; expected base, torso and arms only")
    for site in (TCP_LEFT_SITE, TCP_RIGHT_SITE, HEAD_SITE):
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site) < 0:
            raise ModelError(f"IK model lacks site {site!r}")
    unlimited = [BODY_JOINTS[k] for k, i in enumerate(body_ids) if not model.jnt_limited[i]]
    if unlimited:
        raise ModelError(f"IK joints without position limits: {unlimited}")

    def arr(x: list[int]) -> I64:
        a = np.asarray(x, dtype=np.int64)
        a.setflags(write=False)
        return a

    pan_id = int(model.body(neck.pan_body).id)
    extra: dict[str, object] = {}
    if neck_ids:
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, model.body_quat[pan_id])
        extra = {
            "neck_qadr": arr([int(model.jnt_qposadr[i]) for i in neck_ids]),
            "neck_dofadr": arr([int(model.jnt_dofadr[i]) for i in neck_ids]),
            "R_pan_zero": R.reshape(3, 3),
            "pan_parent_id": int(model.body_parentid[pan_id]),
        }
    rng = model.jnt_range[body_ids].copy()
    lower, upper = rng[:, 0].copy(), rng[:, 1].copy()
    for a in (lower, upper):
        a.setflags(write=False)
    return IkModel(
        model=model,
        names=nm,
        base_qadr=arr([int(model.jnt_qposadr[i]) for i in base_ids]),
        base_dofadr=arr([int(model.jnt_dofadr[i]) for i in base_ids]),
        body_qadr=arr([int(model.jnt_qposadr[i]) for i in body_ids]),
        body_dofadr=arr([int(model.jnt_dofadr[i]) for i in body_ids]),
        body_lower=lower,
        body_upper=upper,
        base_body_id=int(model.body(nm.base_body).id),
        torso_body_id=int(model.body(nm.torso_top_body).id),
        neck=neck,
        pan_body_id=pan_id,
        proxy_groups=groups,
        **extra,  # type: ignore[arg-type]
    )
