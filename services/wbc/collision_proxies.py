"""Capsule/box proxies of the RB-Y1M for the IK's self-collision avoidance, and the groups that are paired.

The link capsules are the vendor's own collision model (rby1-sdk ``models/rby1m/urdf/model_v1.2.urdf``
``<collision>`` capsules; the MJCF carries them untyped in class ``in-model-collision``). Added here: a box
for the mobile base (bounds of its collision meshes), a sphere on the neck pivot for the head and the stereo
camera bracket (valid at any neck angle: it reaches past the farther camera of the pair), a capsule across each
gripper's fingers and a capsule for each wrist camera (the FLIR BFS body with its lens, on its clamp at
``common.robot_model.WRIST_CAMERA_POS``), as the authors' model has ``*_col_*`` geoms for the wrist cameras.
Sizes follow MuJoCo: capsule ``(radius, half-length)`` along the geom's z axis, box half-extents, sphere
radius. ``quat`` is wxyz in the body frame.

Pairs (paper): (base + torso + head) vs each arm, and left arm vs right arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from common.robot_model import HEAD_CAMERA_POS, WRIST_CAMERA_PITCH_DEG, WRIST_CAMERA_POS

#: Rotates a geom's z axis onto the body's x axis (``rpy = 0 pi/2 0`` in the URDF).
Z_TO_X = (0.707107, 0.0, 0.707107, 0.0)
#: Rotates a geom's z axis onto the body's y axis (``rpy = pi/2 0 0``).
Z_TO_Y = (0.707107, 0.707107, 0.0, 0.0)
IDENTITY = (1.0, 0.0, 0.0, 0.0)

Group = Literal["body", "left_arm", "right_arm"]


@dataclass(frozen=True)
class Proxy:
    """One collision primitive attached to a model body."""

    name: str
    body: str
    kind: Literal["capsule", "box", "sphere"]
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = IDENTITY
    group: Group = "body"


#: Wrist camera proxy orientation: its z axis along the camera's optical axis (the link's -z tilted by the pitch
#: toward the fingers, about the link's x axis).
WRIST_CAMERA_QUAT = (
    math.cos(math.radians(WRIST_CAMERA_PITCH_DEG) / 2),
    math.sin(math.radians(WRIST_CAMERA_PITCH_DEG) / 2),
    0.0,
    0.0,
)
#: Head proxy radius: the neck links' meshes (farthest vertex 0.084 m from the pivot) and the stereo bracket
#: (camera centres at HEAD_CAMERA_POS +- half the 0.10 m baseline, with 0.03 m of camera body around each).
HEAD_RADIUS = max(0.09, math.hypot(HEAD_CAMERA_POS[0], 0.05, HEAD_CAMERA_POS[2]) + 0.03)


def _arm(side: Literal["left", "right"]) -> list[Proxy]:
    s = 1.0 if side == "left" else -1.0
    g: Group = "left_arm" if side == "left" else "right_arm"
    p = f"link_{side}_arm_"
    return [
        Proxy(f"{side}_shoulder", f"{p}0", "capsule", (0.075, 0.035), (-0.015, -s * 0.018, -0.008), Z_TO_X, g),
        Proxy(f"{side}_upper_arm", f"{p}1", "capsule", (0.05, 0.1), (0.0, 0.0, -0.1), IDENTITY, g),
        Proxy(f"{side}_elbow", f"{p}2", "capsule", (0.05, 0.04), (0.026, 0.0, -0.276), Z_TO_Y, g),
        Proxy(f"{side}_forearm", f"{p}3", "capsule", (0.04, 0.0575), (-0.031, 0.0, -0.1075), IDENTITY, g),
        Proxy(f"{side}_wrist", f"{p}4", "capsule", (0.035, 0.0475), (0.0, s * 0.038, 0.0175), IDENTITY, g),
        Proxy(f"{side}_hand", f"{p}5", "capsule", (0.075, 0.11065), (0.0, 0.0, -0.08565), IDENTITY, g),
        # Fingers: up to 0.1 m apart along the last link's x axis, 0.20-0.26 m below its origin.
        Proxy(f"{side}_fingers", f"{p}6", "capsule", (0.025, 0.04), (0.0, 0.0, -0.228), Z_TO_X, g),
        # Wrist camera: a 29 mm cube body plus a ~30 mm lens along its optical axis, tilted toward the fingers; a
        # capsule (radius 22 mm, 70 mm long overall) contains both and keeps the contact normals smooth.
        Proxy(f"{side}_wrist_camera", f"{p}6", "capsule", (0.022, 0.013), WRIST_CAMERA_POS, WRIST_CAMERA_QUAT, g),
    ]


PROXIES: tuple[Proxy, ...] = (
    Proxy("base", "base", "box", (0.35, 0.30, 0.18), (0.0, 0.0, 0.196)),
    Proxy("torso_hip", "link_torso_0", "capsule", (0.105, 0.115), (-0.115, 0.0, 0.0), Z_TO_X),
    Proxy("torso_lower", "link_torso_1", "capsule", (0.115, 0.11), (0.01, 0.0, 0.24)),
    Proxy("torso_upper", "link_torso_2", "capsule", (0.095, 0.08), (0.025, 0.0, 0.23)),
    Proxy("torso_waist", "link_torso_4", "capsule", (0.105, 0.1), (-0.07, 0.0, 0.0385), Z_TO_X),
    Proxy("chest", "link_torso_5", "capsule", (0.155, 0.0675), (0.0, 0.0, 0.0075)),
    # Centred on the pan/tilt pivot, so it is right at every neck angle (the IK model welds the neck at zero).
    Proxy("head", "link_head_2", "sphere", (HEAD_RADIUS,)),
    *_arm("left"),
    *_arm("right"),
)

#: Collision pairs as (group A, group B) of proxy groups.
PAIRS: tuple[tuple[Group, Group], ...] = (("body", "left_arm"), ("body", "right_arm"), ("left_arm", "right_arm"))

#: contype/conaffinity bit of the proxies (mink drops pairs that fail MuJoCo's contype/conaffinity test).
PROXY_COLLISION_BIT = 1 << 4
GEOM_PREFIX = "wbc_proxy_"


def geom_name(proxy: Proxy) -> str:
    return GEOM_PREFIX + proxy.name
