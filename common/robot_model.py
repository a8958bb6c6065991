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
