"""The simulated RB-Y1M: the shared MJCF edited with ``mujoco.MjSpec`` (never hand-copied XML).

Edits on top of ``common.robot_model`` (planar base, TCP/head sites):
- wheels are frozen (their joints removed: the base is driven as a planar x/y/yaw body);
- the model's torque motors are replaced by base-frame velocity servos (site transmissions on a ``base_drive``
  site: force along the base's own x and y, torque about its z, so a base-frame command is rotated into the
  world by the current yaw at every physics step), position servos on torso, arms and neck, and one
  force-limited position servo per gripper on the finger with the positive range (the model's equality couples
  the other finger);
- gravity compensation on the robot's links (the real arms run gravity-compensated joint impedance control);
- the neck stereo pair (``head`` = left, ``head_right``) and one camera per wrist (``wrist_left``, ``wrist_right``);
- collision filtering: the robot no longer touches the floor (it cannot leave it), scene objects touch both.

Servo gains are set after compiling, from each joint's diagonal inertia (armature included) at the start posture:
``kp = M_ii (2 pi f)^2``, ``kv = 2 zeta sqrt(kp M_ii)`` minus the joint's own damping.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from common.errors import ModelError
from common.geometry import mat_to_quat
from common.robot_model import (
    COMMAND_JOINTS,
    HEAD_SITE,
    PLANAR_BASE,
    TCP_LEFT_SITE,
    TCP_RIGHT_SITE,
    NameMap,
    shared_spec,
)
from services.sim.cameras import add_rig_cameras, calibrated_rig
from services.sim.config import SimConfig
from simscene.bits import FLOOR_BITS

#: Camera names in the model are the camera ids on the wire.
HEAD_LEFT_CAM = "head"
HEAD_RIGHT_CAM = "head_right"
WRIST_CAMS = {"wrist_left": "left", "wrist_right": "right"}
ALL_CAMERAS = (HEAD_LEFT_CAM, HEAD_RIGHT_CAM, *WRIST_CAMS)
BASE_DRIVE_SITE = "base_drive"
#: Base servos: name -> 6D gear in the base_drive site frame (force x, y, z, torque x, y, z).
BASE_SERVOS = {
    "servo_base_vx": (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "servo_base_vy": (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    "servo_base_wz": (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
}

# Collision bits (simscene.bits): robot geoms keep the model's contype 1 / conaffinity 0 (no self-collision); the
# floor uses bit 2 only, so it never touches the robot; scene objects use both bits.

# MuJoCo cameras look along -z with y up; in the head link frame x is forward, y left, z up.
_R_HEAD_LINK_CAM = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class RobotIndex:
    """Addresses in the compiled model of everything the plant reads or drives (COMMAND_JOINTS order)."""

    qpos: np.ndarray  # (22,) qpos addresses of COMMAND_JOINTS
    dof: np.ndarray  # (22,) dof addresses
    joint_act: np.ndarray  # (22,) actuator ids of the joint position servos
    q_lo: np.ndarray  # (22,) model joint ranges (rad)
    q_hi: np.ndarray
    base_qpos: np.ndarray  # (3,) x, y, yaw
    base_dof: np.ndarray
    base_act: np.ndarray  # (3,) base-frame velocity servos vx, vy, wz
    finger_qpos: np.ndarray  # (2, 2) [left, right] x [finger 1, finger 2]
    finger_act: np.ndarray  # (2,) [left, right] gripper servos
    finger_sign: np.ndarray  # (2,) +1 if the driven finger's range is positive
    base_body: int
    robot_bodies: np.ndarray  # ids of the robot's bodies (base subtree)
    tcp_sites: tuple[int, int]
    head_site: int
    cameras: dict[str, int]

    @staticmethod
    def build(model: mujoco.MjModel, nm: NameMap) -> RobotIndex:
        def jid(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if i < 0:
                raise ModelError(f"joint {name!r} missing from the compiled sim model")
            return i

        def aid(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if i < 0:
                raise ModelError(f"actuator {name!r} missing from the compiled sim model")
            return i

        def sid(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
            if i < 0:
                raise ModelError(f"site {name!r} missing from the compiled sim model")
            return i

        joints = [jid(nm.joint(j)) for j in COMMAND_JOINTS]
        base = [jid(j) for j in PLANAR_BASE]
        fingers = [[jid(f) for f in nm.left_fingers], [jid(f) for f in nm.right_fingers]]
        base_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, nm.base_body)
        robot = [b for b in range(model.nbody) if _in_subtree(model, b, base_body)]
        cams = {}
        for c in ALL_CAMERAS:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c)
            if i < 0:
                raise ModelError(f"camera {c!r} missing from the compiled sim model")
            cams[c] = i
        idx = RobotIndex(
            qpos=np.array([model.jnt_qposadr[j] for j in joints]),
            dof=np.array([model.jnt_dofadr[j] for j in joints]),
            joint_act=np.array([aid(f"servo_{j}") for j in COMMAND_JOINTS]),
            q_lo=np.array([model.jnt_range[j, 0] for j in joints]),
            q_hi=np.array([model.jnt_range[j, 1] for j in joints]),
            base_qpos=np.array([model.jnt_qposadr[j] for j in base]),
            base_dof=np.array([model.jnt_dofadr[j] for j in base]),
            base_act=np.array([aid(n) for n in BASE_SERVOS]),
            finger_qpos=np.array([[model.jnt_qposadr[j] for j in side] for side in fingers]),
            finger_act=np.array([aid("servo_gripper_left"), aid("servo_gripper_right")]),
            finger_sign=np.array([_driven_finger(model, side)[1] for side in fingers], dtype=float),
            base_body=base_body,
            robot_bodies=np.array(robot),
            tcp_sites=(sid(TCP_LEFT_SITE), sid(TCP_RIGHT_SITE)),
            head_site=sid(HEAD_SITE),
            cameras=cams,
        )
        for a in (idx.qpos, idx.dof, idx.q_lo, idx.q_hi):
            a.setflags(write=False)
        return idx


def _in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return root == 0


def _driven_finger(model: mujoco.MjModel, finger_joints: list[int]) -> tuple[int, float]:
    """The finger joint whose range is positive (opening = +q), or the first one with opening = -q."""
    for j in finger_joints:
        lo, hi = model.jnt_range[j]
        if hi > 0 and lo >= 0:
            return j, 1.0
    j = finger_joints[0]
    return j, (1.0 if model.jnt_range[j].sum() > 0 else -1.0)


def _spec_driven_finger(spec: mujoco.MjSpec, names: tuple[str, str]) -> tuple[str, float]:
    for n in names:
        lo, hi = spec.joint(n).range
        if hi > 0 and lo >= 0:
            return n, 1.0
    lo, hi = spec.joint(names[0]).range
    return names[0], (1.0 if lo + hi > 0 else -1.0)


def camera_quat(R_link_cam: np.ndarray) -> np.ndarray:
    return mat_to_quat(R_link_cam)


def _rot_y(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_x(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def add_cameras(spec: mujoco.MjSpec, nm: NameMap, cfg: SimConfig) -> None:
    """The neck stereo pair and the two wrist cameras (MuJoCo convention: the camera looks along its -z);
    placed from the robot's calibration file when the config names one (``services.sim.cameras``)."""
    if cfg.calibration is not None:
        add_rig_cameras(spec, calibrated_rig(cfg.calibration))
        return
    head = spec.body(nm.head_body)
    # Pitch down by head_pitch_deg about the link's y axis (positive = look down), then the camera axes.
    R_head = _rot_y(cfg.mounts.head_pitch_deg) @ _R_HEAD_LINK_CAM
    centre = np.array(cfg.mounts.head_pos)
    left_dir = np.array([0.0, 1.0, 0.0])  # the link's +y is the robot's left
    half = 0.5 * cfg.stereo.baseline_m
    head_cfg = cfg.cameras.head
    for name, sign in ((HEAD_LEFT_CAM, 1.0), (HEAD_RIGHT_CAM, -1.0)):
        c = head.add_camera()
        c.name = name
        c.pos = centre + sign * half * left_dir
        c.quat = camera_quat(R_head)
        c.fovy = head_cfg.fovy_deg
        c.resolution = np.array([head_cfg.width, head_cfg.height], dtype=float)
    for cam, side in WRIST_CAMS.items():
        wcfg = getattr(cfg.cameras, cam)
        body = spec.body(nm.left_ee_body if side == "left" else nm.right_ee_body)
        c = body.add_camera()
        c.name = cam
        c.pos = np.array(cfg.mounts.wrist_pos)
        # Identity = looking along the link's -z (the fingers), image up = link +y (away from the fingers);
        # pitch about the link's x axis tilts the view toward the fingers.
        c.quat = camera_quat(_rot_x(-cfg.mounts.wrist_pitch_deg))
        c.fovy = wcfg.fovy_deg
        c.resolution = np.array([wcfg.width, wcfg.height], dtype=float)


def _add_servos(spec: mujoco.MjSpec, nm: NameMap, cfg: SimConfig) -> None:
    """Replace every actuator of the model by our servos (placeholder gains; ``tune_gains`` sets them)."""
    for a in list(spec.actuators):
        spec.delete(a)
    site = spec.body(nm.base_body).add_site()
    site.name = BASE_DRIVE_SITE
    site.group = 5
    for name, gear in BASE_SERVOS.items():
        a = spec.add_actuator()
        a.name = name
        a.target = BASE_DRIVE_SITE
        a.trntype = mujoco.mjtTrn.mjTRN_SITE
        a.gear = np.array(gear)
        a.set_to_velocity(kv=1.0)
    for ours in COMMAND_JOINTS:
        a = spec.add_actuator()
        a.name = f"servo_{ours}"
        a.target = nm.joint(ours)
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=1.0, kv=0.0)
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    for side, fingers in (("left", nm.left_fingers), ("right", nm.right_fingers)):
        joint, _sign = _spec_driven_finger(spec, fingers)
        a = spec.add_actuator()
        a.name = f"servo_gripper_{side}"
        a.target = joint
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=1.0, kv=0.0)
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = np.array([-cfg.gripper.force_limit_n, cfg.gripper.force_limit_n])


def _freeze_wheels(spec: mujoco.MjSpec, nm: NameMap) -> None:
    for w in nm.wheels:
        j = spec.joint(w)
        if j is not None:
            spec.delete(j)


def _robot_bodies(spec: mujoco.MjSpec, nm: NameMap) -> list[mujoco.MjsBody]:
    base = spec.body(nm.base_body)
    return [base, *base.find_all(mujoco.mjtObj.mjOBJ_BODY)]


def _filter_floor(spec: mujoco.MjSpec, nm: NameMap) -> None:
    base = spec.body(nm.base_body)
    robot_geoms = {g.name for g in base.find_all(mujoco.mjtObj.mjOBJ_GEOM) if g.name}
    for g in spec.worldbody.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_PLANE and g.name not in robot_geoms:
            g.contype = FLOOR_BITS
            g.conaffinity = FLOOR_BITS


def build_robot_spec(cfg: SimConfig) -> tuple[mujoco.MjSpec, NameMap]:
    """Load the configured MJCF and apply every sim edit (scenes and render profile are added later)."""
    spec, nm = shared_spec(cfg.mjcf)
    _freeze_wheels(spec, nm)
    _add_servos(spec, nm, cfg)
    add_cameras(spec, nm, cfg)
    _filter_floor(spec, nm)
    if cfg.joints.gravity_compensation:
        for b in _robot_bodies(spec, nm):
            b.gravcomp = 1.0
    spec.option.timestep = cfg.physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = 50
    spec.option.tolerance = 1e-8
    size = max(c.width for _, c in cfg.cameras.items()), max(c.height for _, c in cfg.cameras.items())
    if cfg.calibration is not None:
        rig = calibrated_rig(cfg.calibration).values()
        size = max(size[0], *(c.width for c in rig)), max(size[1], *(c.height for c in rig))
    spec.visual.global_.offwidth = max(int(size[0]), 64)
    spec.visual.global_.offheight = max(int(size[1]), 64)
    return spec, nm


def tune_gains(model: mujoco.MjModel, data: mujoco.MjData, idx: RobotIndex, cfg: SimConfig) -> np.ndarray:
    """Set servo gains from the joint-space inertia at the current configuration (call after ``mj_forward``);
    returns that inertia's diagonal (nv,)."""
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)

    def set_pd(act: int, kp: float, kv: float) -> None:
        model.actuator_gainprm[act, 0] = kp
        model.actuator_biasprm[act, 1] = -kp
        model.actuator_biasprm[act, 2] = -kv

    w = 2.0 * np.pi * cfg.joints.bandwidth_hz
    zeta = cfg.joints.damping_ratio
    for act, dof in zip(idx.joint_act, idx.dof, strict=True):
        m = M[dof, dof]
        kp = m * w * w
        kv = max(0.0, 2.0 * zeta * np.sqrt(kp * m) - model.dof_damping[dof])
        set_pd(int(act), kp, kv)
    wg = 2.0 * np.pi * cfg.gripper.bandwidth_hz
    for side in range(2):
        dofs = [model.jnt_dofadr[_joint_of_qpos(model, q)] for q in idx.finger_qpos[side]]
        m = float(sum(M[d, d] for d in dofs))  # the coupled finger moves with the driven one
        kp = m * wg * wg
        kv = max(0.0, 2.0 * np.sqrt(kp * m) - float(sum(model.dof_damping[d] for d in dofs)))
        set_pd(int(idx.finger_act[side]), kp, kv)
    wb = 2.0 * np.pi * cfg.base.servo_hz
    for act, dof in zip(idx.base_act, idx.base_dof, strict=True):
        model.actuator_gainprm[act, 0] = M[dof, dof] * wb
        model.actuator_biasprm[act, 2] = -M[dof, dof] * wb
    return np.diag(M).copy()


def _joint_of_qpos(model: mujoco.MjModel, qadr: int) -> int:
    return int(np.flatnonzero(model.jnt_qposadr == qadr)[0])
