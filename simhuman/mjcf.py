"""The human rig as MuJoCo bodies (``mujoco.MjSpec``): two mocap grippers with force-limited fingers, finger tags,
phones and their cameras, and a mocap cap phone. No robot.

- A gripper is a free body in our TCP frame ``P`` (``rig``), welded stiffly to a mocap target that the person's
  motion moves (a person's arm is far stronger than a cloth; a mocap body itself has no velocity, so friction
  could not carry anything). Its two fingers are bodies on slide joints along the opening axis, each driven by a
  position servo whose force is limited to the hand's squeeze (``GripperRig.squeeze_force_n``): closing on an
  object stops at the object and presses it, so a grasp holds by friction as in the robot sim. Only the finger
  pads collide (with scene objects and furniture, like the robot's geoms); fin-ray bodies, rail, handle, phone
  and mount are visual.
- Finger tags are textured quads (the ArUco image of their ID with a one-cell white border), on the finger
  bodies, so their tvecs follow the opening.
- Cameras: per gripper ``<side>_main`` (the phone's main camera, ARKit axes = MuJoCo camera axes) and
  ``<side>_ultrawide``; ``head_main`` on the cap. Their pinhole intrinsics are set exactly (``set_intrinsics``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from common.geometry import mat_to_quat
from hommi.data.iphone import tags as tagmod
from simhuman.rig import GRIPPERS, CameraSizes, CapRig, GripperRig
from simscene.bits import ROBOT_CONAFFINITY, ROBOT_CONTYPE

#: The finger pads collide like the robot's geoms (simscene.bits): with scene objects, not each other or the floor.
HAND_CONTYPE, HAND_CONAFFINITY = ROBOT_CONTYPE, ROBOT_CONAFFINITY
FINGER_MASS_KG = 0.05
#: The gripper with its phone (kg), and how stiffly the hand holds it to where the person moves it: a weld to a
#: mocap target with this time constant (s). A dynamic gripper (not a mocap body itself) has real velocities, so
#: its fingers drag a pinched object by friction.
GRIPPER_MASS_KG = 0.8
HAND_TIMECONST_S = 0.005
#: Rotor-like inertia of a finger's slide (kg): as the robot model's fingers (armature 10), it makes the contact
#: stiff against the light cloth so a squeeze does not sink through the fold.
FINGER_ARMATURE_KG = 1.0
CAP_BODY = "human_cap"
HEAD_CAMERA = "head_main"
HEAD_ULTRAWIDE = "head_ultrawide"


def gripper_body(side: str) -> str:
    return f"human_gripper_{side}"


def gripper_target(side: str) -> str:
    return f"human_gripper_{side}_target"


def finger_joint(side: str, finger: int) -> str:
    return f"human_gripper_{side}_finger{finger}"


def finger_actuator(side: str, finger: int) -> str:
    return f"human_gripper_{side}_finger{finger}_servo"


def main_camera(side: str) -> str:
    return f"{side}_main"


def ultrawide_camera(side: str) -> str:
    return f"{side}_ultrawide"


def set_intrinsics(cam: mujoco.MjsCamera, K: np.ndarray, size: tuple[int, int]) -> None:
    """A pinhole camera with intrinsics ``K`` at ``size`` (w, h). MuJoCo's principal point is an offset from the
    image centre (pixel-centre convention), positive toward -u and -v; rendering at another size scales ``K``
    with the same pixel-centre convention (``rig.scale_intrinsics``). Tested in tests/demos/test_cameras.py."""
    w, h = size
    cam.resolution = np.array([w, h], dtype=float)
    cam.sensor_size = np.array([w * 1e-3, h * 1e-3])
    cam.focal_pixel = np.array([K[0, 0], K[1, 1]])
    cam.principal_pixel = np.array([(w - 1) / 2 - K[0, 2], (h - 1) / 2 - K[1, 2]])


def _material(spec: mujoco.MjSpec, name: str, rgba: tuple[float, float, float, float]) -> str:
    if spec.material(name) is None:
        m = spec.add_material()
        m.name = name
        m.rgba = np.array(rgba)
        m.specular = 0.2
    return name


def _tag_material(spec: mujoco.MjSpec, tag_id: int) -> str:
    name = f"human_tag_{tag_id}"
    if spec.material(name) is not None:
        return name
    cell = 16
    img = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(tagmod.TAG_DICT), tag_id, 6 * cell)
    img = cv2.copyMakeBorder(img, cell, cell, cell, cell, cv2.BORDER_CONSTANT, value=255)
    rgb = np.repeat(img[::-1, :, None], 3, axis=2)  # MuJoCo's texture rows run bottom-up
    t = spec.add_texture()
    t.name = name
    t.type = mujoco.mjtTexture.mjTEXTURE_2D
    t.width, t.height, t.nchannel = rgb.shape[1], rgb.shape[0], 3
    t.data = np.ascontiguousarray(rgb).tobytes()
    m = spec.add_material()
    m.name = name
    m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
    m.rgba = np.array([1.0, 1.0, 1.0, 1.0])
    m.specular = 0.0
    m.shininess = 0.0
    m.emission = 0.5  # printed paper under the phone's auto-exposure: readable at any angle to the light
    return name


def _tag_mesh(spec: mujoco.MjSpec, size_m: float) -> str:
    """A thin textured plate: the marker (``size_m``) plus a white border of one cell (1/6 of it) per side, in
    the ArUco frame (x right, y up, z toward the viewer), its front face at z = 0."""
    name = f"human_tag_plate_{round(size_m * 1e4)}"
    if spec.mesh(name) is not None:
        return name
    h = size_m * 8 / 6 / 2
    m = spec.add_mesh()
    m.name = name
    d = -0.0008
    m.uservert = [-h, -h, 0, h, -h, 0, h, h, 0, -h, h, 0, -h, -h, d, h, -h, d, h, h, d, -h, h, d]
    m.usertexcoord = [0, 0, 1, 0, 1, 1, 0, 1, 0, 0, 1, 0, 1, 1, 0, 1]
    faces = [0, 1, 2, 0, 2, 3, 4, 6, 5, 4, 7, 6, 0, 4, 5, 0, 5, 1, 1, 5, 6, 1, 6, 2, 2, 6, 7, 2, 7, 3, 3, 7, 4, 3, 4, 0]
    m.userface = faces
    m.userfacetexcoord = faces
    return name


def _box(
    body: mujoco.MjsBody,
    name: str,
    half: tuple[float, float, float],
    pos: np.ndarray | tuple[float, float, float],
    mat: str,
    *,
    quat: np.ndarray | None = None,
    collide: bool = False,
    friction: float = 1.0,
    torsional_m: float = 0.005,
    mass: float = 0.0,
) -> mujoco.MjsGeom:
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = np.array(half)
    g.pos = np.asarray(pos, dtype=float)
    if quat is not None:
        g.quat = quat
    g.material = mat
    if collide:
        g.contype, g.conaffinity = HAND_CONTYPE, HAND_CONAFFINITY
        g.friction = np.array([friction, torsional_m, 0.0001])
        g.condim = 4
    else:
        g.contype = g.conaffinity = 0
        g.group = 1
    g.mass = mass
    return g


def _camera(body: mujoco.MjsBody, name: str, T_body_cam: np.ndarray, K: np.ndarray, size: tuple[int, int]) -> None:
    c = body.add_camera()
    c.name = name
    c.pos = T_body_cam[:3, 3]
    c.quat = mat_to_quat(T_body_cam[:3, :3])  # ARKit camera axes are MuJoCo's (looks along -z, y up)
    set_intrinsics(c, K, size)


@dataclass(frozen=True)
class RigNames:
    grippers: dict[str, str]
    cap: str
    cameras: dict[str, str]


def add_gripper(spec: mujoco.MjSpec, side: str, rig: GripperRig, sizes: CameraSizes) -> None:
    """One gripper (mocap body ``human_gripper_<side>`` in our TCP frame) with fingers, tags, phone, cameras."""
    grey = _material(spec, "human_gripper_grey", (0.25, 0.25, 0.27, 1.0))
    pad_mat = _material(spec, "human_finger_pad", (0.08, 0.08, 0.08, 1.0))
    finray = _material(spec, "human_finray", (0.85, 0.55, 0.15, 1.0))
    phone = _material(spec, "human_phone", (0.12, 0.12, 0.14, 1.0))
    target = spec.worldbody.add_body()
    target.name = gripper_target(side)
    target.mocap = True
    b = spec.worldbody.add_body()
    b.name = gripper_body(side)
    b.add_freejoint().name = f"{b.name}_free"
    b.gravcomp = 1.0
    b.explicitinertial = True
    b.mass = GRIPPER_MASS_KG
    b.inertia = np.array([0.004, 0.004, 0.002])
    eq = spec.add_equality()
    eq.name = f"{b.name}_hand"
    eq.type = mujoco.mjtEq.mjEQ_WELD
    eq.objtype = mujoco.mjtObj.mjOBJ_BODY
    eq.name1, eq.name2 = target.name, b.name
    eq.solref = np.array([HAND_TIMECONST_S, 1.0])
    # rail across the finger bases and the handle below it (visual; behind the tags as the camera sees them)
    _box(b, f"{b.name}_rail", (0.075, 0.012, 0.012), (0.0, 0.02, 0.128), grey)
    _box(b, f"{b.name}_handle", (0.016, 0.055, 0.018), (0.0, -0.045, 0.15), grey)
    # phone (landscape, main camera near one end) and its mount to the rail (visual)
    T_P_I = rig.T_P_I()
    R = T_P_I[:3, :3]
    q = mat_to_quat(R)
    centre_I = np.array([-0.052, -0.018, 0.0045])
    _box(b, f"{b.name}_phone", (0.0735, 0.0357, 0.0042), T_P_I[:3, :3] @ centre_I + T_P_I[:3, 3], phone, quat=q)
    mount_top = T_P_I[:3, :3] @ np.array([-0.01, -0.05, 0.02]) + T_P_I[:3, 3]
    mid = 0.5 * (mount_top + np.array([0.0, 0.03, 0.14]))
    _box(b, f"{b.name}_mount", (0.012, 0.5 * abs(mount_top[1] - 0.03) + 0.01, 0.01), mid, grey)
    _camera(b, main_camera(side), T_P_I, rig.K_main(sizes.wrist_main), sizes.wrist_main)
    _camera(b, ultrawide_camera(side), rig.T_P_U(), rig.K_ultrawide(sizes.ultrawide), sizes.ultrawide)
    m_eff = FINGER_MASS_KG + FINGER_ARMATURE_KG
    # stiff enough that a closed hand presses with its full squeeze once a finger is 2 mm short of its target
    kp = max(m_eff * (2 * np.pi * rig.finger_bandwidth_hz) ** 2, rig.squeeze_force_n / 0.002)
    kv = 2.0 * np.sqrt(kp * m_eff)
    plate = _tag_mesh(spec, rig.tag_size_m)
    for k, tag_id in enumerate(rig.tag_ids(side)):
        s = -1.0 if k == 0 else 1.0
        f = b.add_body()
        f.name = f"{b.name}_finger{k}_body"
        f.gravcomp = 1.0
        j = f.add_joint()
        j.name = finger_joint(side, k)
        j.type = mujoco.mjtJoint.mjJNT_SLIDE
        j.axis = np.array([s, 0.0, 0.0])  # q = distance of the inner face from the centre (m), opening = 2 q
        j.range = np.array([0.0, rig.max_opening_m / 2])
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.damping = np.array([0.5, 0.0, 0.0])
        j.armature = FINGER_ARMATURE_KG
        # pad (collides): the inner face at x = 0 of the finger body, tip 6 mm beyond the TCP
        _box(
            f,
            f"{f.name}_pad",
            (0.003, 0.011, 0.026),
            (s * 0.003, 0.0, 0.02),
            pad_mat,
            collide=True,
            friction=rig.finger_friction,
            torsional_m=rig.finger_torsional_friction_m,
            mass=FINGER_MASS_KG,
        )
        # fin-ray body from the pad back and up to the tag (visual)
        _box(f, f"{f.name}_finray", (0.0035, 0.016, 0.024), (s * 0.0035, 0.014, 0.066), finray)
        _box(f, f"{f.name}_base", (0.011, 0.014, 0.011), (s * 0.011, 0.034, 0.1), finray)
        # tag (visual), at its pose for a closed gripper: the finger body carries it along x
        T_tag = rig.T_P_tag(k, 0.0)
        g = f.add_geom()
        g.name = f"{f.name}_tag{tag_id}"
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = plate
        g.material = _tag_material(spec, tag_id)
        g.pos = T_tag[:3, 3]
        g.quat = mat_to_quat(T_tag[:3, :3])
        g.contype = g.conaffinity = 0
        g.group = 1
        g.mass = 0.0
        a = spec.add_actuator()
        a.name = finger_actuator(side, k)
        a.target = j.name
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=kp, kv=kv)
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = np.array([-rig.squeeze_force_n, rig.squeeze_force_n])
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = np.array([0.0, rig.max_opening_m / 2])


def add_cap(spec: mujoco.MjSpec, sizes: CameraSizes) -> None:
    """The cap phone: a mocap body in the cap phone's ARKit camera frame, its main camera at the origin."""
    phone = _material(spec, "human_phone", (0.12, 0.12, 0.14, 1.0))
    cap = _material(spec, "human_cap", (0.6, 0.1, 0.1, 1.0))
    b = spec.worldbody.add_body()
    b.name = CAP_BODY
    b.mocap = True
    _box(b, f"{CAP_BODY}_phone", (0.0735, 0.0357, 0.0042), (-0.052, -0.018, 0.0045), phone)
    _box(b, f"{CAP_BODY}_brim", (0.09, 0.006, 0.07), (0.0, -0.05, 0.08), cap)
    _camera(b, HEAD_CAMERA, np.eye(4), GripperRig.K_main(sizes.head_main), sizes.head_main)
    T_I_U = np.eye(4)
    T_I_U[:3, 3] = GripperRig().ultrawide_offset_m
    _camera(b, HEAD_ULTRAWIDE, T_I_U, GripperRig.K_ultrawide(sizes.ultrawide), sizes.ultrawide)


def add_rig(spec: mujoco.MjSpec, gripper: GripperRig, cap: CapRig, sizes: CameraSizes) -> RigNames:
    """Both grippers and the cap; returns the names of what was added."""
    del cap  # its geometry enters through the motion (the camera pose), not the body
    for side in GRIPPERS:
        add_gripper(spec, side, gripper, sizes)
    add_cap(spec, sizes)
    cams = {HEAD_CAMERA: HEAD_CAMERA, HEAD_ULTRAWIDE: HEAD_ULTRAWIDE} | {
        main_camera(s): main_camera(s) for s in GRIPPERS
    }
    cams |= {ultrawide_camera(s): ultrawide_camera(s) for s in GRIPPERS}
    return RigNames({s: gripper_body(s) for s in GRIPPERS}, CAP_BODY, cams)


__all__ = [
    "CAP_BODY",
    "FINGER_MASS_KG",
    "HAND_CONAFFINITY",
    "HAND_CONTYPE",
    "HEAD_CAMERA",
    "HEAD_ULTRAWIDE",
    "RigNames",
    "add_cap",
    "add_gripper",
    "add_rig",
    "finger_actuator",
    "finger_joint",
    "gripper_body",
    "main_camera",
    "set_intrinsics",
    "ultrawide_camera",
]
