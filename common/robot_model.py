"""The RB-Y1M model: where the MJCF comes from, every name the code depends on, and the edits shared by the
sim and the WBC (planar holonomic base, TCP and head sites), done with ``mujoco.MjSpec``.

MJCF resolution order: explicit path (config) -> ``$HOMMI_RBY1_MJCF`` -> the copy shipped in the repository
(``models/rby1m/model_v1.2.xml``: the upstream model with slimmed meshes, see its README). A path that is named
but missing is an error, never a silent fall-through to the next source.

Names live in one ``NameMap``; a model that lacks one fails with ``ModelError`` listing what is missing.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from common.errors import ModelError, options

ENV_MJCF = "HOMMI_RBY1_MJCF"

#: Order of joints on the RobotCommand / RobotState wire (torso, left arm, right arm, neck).
TORSO = tuple(f"torso_{i}" for i in range(6))
LEFT_ARM = tuple(f"left_arm_{i}" for i in range(7))
RIGHT_ARM = tuple(f"right_arm_{i}" for i in range(7))
HEAD = ("head_0", "head_1")
BODY_JOINTS = TORSO + LEFT_ARM + RIGHT_ARM  # the IK's joints besides the base
COMMAND_JOINTS = BODY_JOINTS + HEAD
PLANAR_BASE = ("base_x", "base_y", "base_yaw")  # added by ``make_planar_base``

#: Gripper opening range: each finger slides 0..0.05 m, width = sum of both fingers.
GRIPPER_WIDTH_MAX = 0.1

#: Viewing direction of the head frame (``RobotState.head_pose``, the neck-tilt link): x forward, z up.
HEAD_FORWARD_AXIS = (1.0, 0.0, 0.0)
#: Approach direction of a gripper in its TCP frame (the arm lies on +z).
TCP_APPROACH_AXIS = (0.0, 0.0, -1.0)

# ------------------------------------------------------------------------------------------------ robot facts
# Every number the sim, the WBC and the driver share lives here once (services read these as defaults).

#: Joint velocity limits (rad/s). Torso and arms: the vendor URDF (rby1-sdk ``models/rby1m/urdf/model_v1.2.urdf``):
#: torso_0..2 120 deg/s, torso_3..5 180 deg/s, arm joints 0..3 180 deg/s, 4..5 360 deg/s, 6 120 deg/s (the HoMMI
#: authors' config uses 180 deg/s for torso_2 and 360 deg/s for arm_6; the URDF is followed here). Neck: 180 deg/s.
#: The MJCF carries no velocity limits.
JOINT_VELOCITY_LIMITS: dict[str, float] = {
    **{f"torso_{i}": 2.0943951 for i in range(3)},
    **{f"torso_{i}": 3.14159265 for i in range(3, 6)},
    **{
        f"{side}_arm_{i}": v
        for side in ("left", "right")
        for i, v in enumerate((3.14159265, 3.14159265, 3.14159265, 3.14159265, 6.28318531, 6.28318531, 2.0943951))
    },
    "head_0": 3.14,
    "head_1": 3.14,
}

#: Mecanum base limits in the base frame: translation speed |(vx, vy)| (m/s), yaw rate |wz| (rad/s), and the
#: acceleration its velocity reference follows (m/s^2, rad/s^2; the sim's values: not yet measured on the robot).
BASE_MAX_LINEAR_VELOCITY = 1.0
BASE_MAX_ANGULAR_VELOCITY = 1.0
BASE_MAX_LINEAR_ACC = 1.0
BASE_MAX_ANGULAR_ACC = 2.0

#: Neck position limits (rad) of the RB-Y1 SDK (``head_1`` positive looks down); the custom camera bracket's pitch
#: stop (paper appendix) may narrow them further per robot.
NECK_LIMITS: dict[str, tuple[float, float]] = {"head_0": (-0.523, 0.523), "head_1": (-0.35, 1.57)}

#: Head camera (left image of the neck stereo pair) optical centre in the neck-tilt link frame (m; x forward,
#: z up) and its downward pitch on the bracket (deg). The gaze is aimed from this point.
HEAD_CAMERA_POS: tuple[float, float, float] = (0.06, 0.0, 0.05)
HEAD_CAMERA_PITCH_DEG = 0.0
#: Wrist camera in the last arm link's frame (m; fingers point along -z, open along x) and its tilt toward the
#: fingers (deg). Mirror-free: the same offset on both arms (the clamp sits on the link's +y side).
WRIST_CAMERA_POS: tuple[float, float, float] = (0.0, 0.09, -0.15)
WRIST_CAMERA_PITCH_DEG = 20.0

#: The nominal, human-matched start pose (deg) the robot is ramped to before it accepts commands; the WBC takes
#: its nominal posture, CoM reference and frozen joints from it (paper: q_nom = the initial pose, set to match
#: the human posture of the demonstrations). The paper gives no per-task values; the HoMMI authors use one pose
#: for every task (rby1-wbc ``config/wbc.yaml`` ``init_position``), so every preset maps to it. Unnamed joints 0.
NOMINAL_POSE_DEG: dict[str, float] = {
    "torso_1": 45.0,
    "torso_2": -90.0,
    "torso_3": 45.0,
    "left_arm_1": 5.0,
    "left_arm_3": -120.0,
    "left_arm_5": 55.0,
    "left_arm_6": -90.0,
    "right_arm_1": -5.0,
    "right_arm_3": -120.0,
    "right_arm_5": 55.0,
    "right_arm_6": 90.0,
    "head_1": 35.0,
}
NOMINAL_POSES_DEG: dict[str, dict[str, float]] = {
    "laundry": NOMINAL_POSE_DEG,
    "delivery": NOMINAL_POSE_DEG,
    "tablescape": NOMINAL_POSE_DEG,
}


def velocity_limits(names: tuple[str, ...] = COMMAND_JOINTS) -> np.ndarray:
    """``JOINT_VELOCITY_LIMITS`` as an array in ``names`` order (rad/s)."""
    return np.array([JOINT_VELOCITY_LIMITS[n] for n in names], dtype=np.float64)


def nominal_pose(preset: str) -> np.ndarray:
    """The nominal pose of a task preset in COMMAND_JOINTS order (rad); ``ModelError`` names the valid presets."""
    if preset not in NOMINAL_POSES_DEG:
        raise ModelError(f"no nominal pose for preset {preset!r}; valid: {options(NOMINAL_POSES_DEG)}")
    q = np.zeros(len(COMMAND_JOINTS))
    for name, deg in NOMINAL_POSES_DEG[preset].items():
        q[COMMAND_JOINTS.index(name)] = np.radians(deg)
    return q


@dataclass(frozen=True)
class NameMap:
    """Every model name the code relies on. ``joints`` maps our names to the model's."""

    base_body: str = "base"
    free_joint: str = "world_j"
    torso_top_body: str = "link_torso_5"
    head_body: str = "link_head_2"
    left_ee_body: str = "link_left_arm_6"
    right_ee_body: str = "link_right_arm_6"
    wheels: tuple[str, ...] = ("wheel_fr", "wheel_fl", "wheel_rr", "wheel_rl")
    left_fingers: tuple[str, str] = ("gripper_finger_l1", "gripper_finger_l2")
    right_fingers: tuple[str, str] = ("gripper_finger_r1", "gripper_finger_r2")
    #: TCP in the last arm link's frame: between the fingertips, on the link's -z axis (metres).
    tcp_offset: tuple[float, float, float] = (0.0, 0.0, -0.2601)
    joints: dict[str, str] = field(default_factory=lambda: {n: n for n in COMMAND_JOINTS})

    def joint(self, ours: str) -> str:
        return self.joints[ours]


SDK_NAMES = NameMap()
NAME_MAPS: dict[str, NameMap] = {"rby1_sdk": SDK_NAMES}

# Sites added to the model (our names, not the model's).
TCP_LEFT_SITE = "tcp_left"
TCP_RIGHT_SITE = "tcp_right"
HEAD_SITE = "head"


#: The RB-Y1M model shipped with the project (Apache-2.0, LICENSE and NOTICE beside it).
BUNDLED_MJCF = Path(__file__).resolve().parents[1] / "models" / "rby1m" / "model_v1.2.xml"


def resolve_mjcf(path: str | os.PathLike[str] | None = None) -> Path:
    """The MJCF to load: ``path``, else ``$HOMMI_RBY1_MJCF``, else ``BUNDLED_MJCF``; ``ModelError`` if the
    chosen file does not exist (named with where the path came from)."""
    if path:
        p, source = Path(path).expanduser(), "config"
    elif os.environ.get(ENV_MJCF):
        p, source = Path(os.environ[ENV_MJCF]).expanduser(), f"${ENV_MJCF}"
    else:
        p, source = BUNDLED_MJCF, "the copy in the repository"
    if not p.is_file():
        raise ModelError(f"RB-Y1M MJCF {str(p)!r} does not exist (from {source})")
    return p.resolve()


def detect_names(spec: mujoco.MjSpec) -> NameMap:
    """The name map whose names all exist in ``spec``; ``ModelError`` lists what each candidate misses."""
    problems = []
    for label, nm in NAME_MAPS.items():
        missing = missing_names(spec, nm)
        if not missing:
            return nm
        problems.append(f"{label}: missing {options(missing)}")
    raise ModelError("the MJCF matches no known RB-Y1M name map: " + "; ".join(problems))


def missing_names(spec: mujoco.MjSpec, nm: NameMap) -> list[str]:
    bodies = {b.name for b in spec.bodies}
    joints = {j.name for j in spec.joints}
    want_bodies = [nm.base_body, nm.torso_top_body, nm.head_body, nm.left_ee_body, nm.right_ee_body]
    want_joints = [*nm.joints.values(), *nm.wheels, *nm.left_fingers, *nm.right_fingers]
    return [f"body {b}" for b in want_bodies if b not in bodies] + [
        f"joint {j}" for j in want_joints if j not in joints
    ]


def load_spec(path: str | os.PathLike[str] | None = None) -> tuple[mujoco.MjSpec, NameMap]:
    """Load the MJCF as an editable spec and check every name we depend on."""
    p = resolve_mjcf(path)
    try:
        spec = mujoco.MjSpec.from_file(str(p))
    except Exception as e:
        raise ModelError(f"cannot load MJCF {str(p)!r}: {e}") from e
    return spec, detect_names(spec)


def make_planar_base(spec: mujoco.MjSpec, nm: NameMap) -> None:
    """Replace the base's free joint by slide x, slide y and hinge yaw (``PLANAR_BASE``), base on the floor."""
    base = spec.body(nm.base_body)
    if base is None:
        raise ModelError(f"base body {nm.base_body!r} not found")
    for j in list(base.joints):
        if j.name == nm.free_joint or j.type == mujoco.mjtJoint.mjJNT_FREE:
            spec.delete(j)
    for name, jtype, axis in (
        (PLANAR_BASE[0], mujoco.mjtJoint.mjJNT_SLIDE, (1.0, 0.0, 0.0)),
        (PLANAR_BASE[1], mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 1.0, 0.0)),
        (PLANAR_BASE[2], mujoco.mjtJoint.mjJNT_HINGE, (0.0, 0.0, 1.0)),
    ):
        j = base.add_joint()
        j.name = name
        j.type = jtype
        j.axis = np.array(axis)
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        j.range = np.array([0.0, 0.0])
        j.armature = 0.0
        j.damping = np.zeros(3)
        j.frictionloss = 0.0


@dataclass(frozen=True)
class ArmReach:
    """A sphere fixed to the base that an arm's TCP can never leave, whatever its torso and arm joints do.

    ``centre`` is in the base body's frame (m), ``radius`` in metres. From the model's kinematic chain (the
    triangle inequality, link by link): ``|TCP - centre| <= radius`` in every configuration. A target outside the
    sphere (plus the distance the base can travel meanwhile) cannot be reached."""

    centre: tuple[float, float, float]
    radius: float

    def centre_in(self, base_pos: np.ndarray, base_rot: np.ndarray) -> np.ndarray:
        """The centre in the frame ``base_pos``/``base_rot`` (3,) / (3, 3) place the base body in."""
        return np.asarray(base_pos, dtype=np.float64) + np.asarray(base_rot, dtype=np.float64) @ self.centre


def arm_reach(model: mujoco.MjModel, base_body: str, tcp_site: str) -> ArmReach:
    """The reach sphere of the TCP site ``tcp_site`` around the base body ``base_body`` of a compiled model.

    Walking from the site to the base: each body's origin lies at most ``|body_pos| + 2 sum |hinge anchor|``
    (+ the largest slide travel) from its parent's, and the site at ``|site_pos|`` from its body. The first body
    below the base contributes its anchor terms only: when its joints turn about its own origin (every RB-Y1M
    joint does) that origin is fixed in the base frame and is the centre. A ball joint, a free joint or an
    unlimited slide on the chain has no bound: ``ModelError``."""
    base_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base_body)
    site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tcp_site)
    if base_id < 0 or site_id < 0:
        raise ModelError(f"arm_reach: no body {base_body!r} or no site {tcp_site!r} in the model")
    radius = float(np.linalg.norm(model.site_pos[site_id]))
    b = int(model.site_bodyid[site_id])
    root = -1
    while b != base_id:
        if b == 0:
            raise ModelError(f"arm_reach: site {tcp_site!r} is not below body {base_body!r}")
        parent = int(model.body_parentid[b])
        if parent != base_id:
            radius += float(np.linalg.norm(model.body_pos[b]))
        else:
            root = b
        for j in range(int(model.body_jntadr[b]), int(model.body_jntadr[b] + model.body_jntnum[b])):
            jtype = model.jnt_type[j]
            if jtype == mujoco.mjtJoint.mjJNT_HINGE:
                radius += 2.0 * float(np.linalg.norm(model.jnt_pos[j]))
            elif jtype == mujoco.mjtJoint.mjJNT_SLIDE and model.jnt_limited[j]:
                radius += float(np.max(np.abs(model.jnt_range[j])))
            else:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                raise ModelError(f"arm_reach: joint {name!r} on the chain to {tcp_site!r} has no bounded reach")
        b = parent
    if root < 0:  # the site sits on the base itself
        return ArmReach(tuple(float(v) for v in model.site_pos[site_id]), 0.0)  # type: ignore[arg-type]
    c = model.body_pos[root]
    return ArmReach((float(c[0]), float(c[1]), float(c[2])), radius)


def add_frame_sites(spec: mujoco.MjSpec, nm: NameMap) -> None:
    """Add the TCP sites (one per gripper) and a head site at the neck-tilt link origin."""
    for site_name, body_name in ((TCP_LEFT_SITE, nm.left_ee_body), (TCP_RIGHT_SITE, nm.right_ee_body)):
        body = spec.body(body_name)
        s = body.add_site()
        s.name = site_name
        s.pos = np.array(nm.tcp_offset)
        s.size = np.array([0.01, 0.01, 0.01])
        s.group = 5
    head = spec.body(nm.head_body)
    s = head.add_site()
    s.name = HEAD_SITE
    s.size = np.array([0.01, 0.01, 0.01])
    s.group = 5


def shared_spec(path: str | os.PathLike[str] | None = None) -> tuple[mujoco.MjSpec, NameMap]:
    """The MJCF with the edits every consumer shares (planar base, TCP and head sites), still editable."""
    spec, nm = load_spec(path)
    make_planar_base(spec, nm)
    add_frame_sites(spec, nm)
    return spec, nm


def kinematic_model(
    path: str | os.PathLike[str] | None = None, purpose: str = "kinematics"
) -> tuple[mujoco.MjModel, NameMap]:
    """``shared_spec`` compiled (forward kinematics only: the driver's state poses, the viewer, FK references).

    ``purpose`` names the consumer in the ``ModelError`` a bad MJCF raises."""
    spec, nm = shared_spec(path)
    try:
        return spec.compile(), nm
    except Exception as e:
        raise ModelError(f"cannot compile the RB-Y1M model for {purpose}: {e}") from e
