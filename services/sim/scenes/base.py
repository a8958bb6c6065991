"""What a task scene is: bodies added to the robot's spec, a seeded layout, and a success predicate.

A scene builds its bodies once (``build``), binds to the compiled model (``bind``), lays itself out from a seeded
generator at every reset (``randomize``: furniture are mocap bodies, so a new layout needs no recompile) and
evaluates its success predicate on the sim state (``evaluate``). Scene objects collide with the robot, the floor
and each other (``model.OBJECT_BITS``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from services.sim.model import OBJECT_BITS


@dataclass(frozen=True)
class StartPose:
    """Robot base start pose in the world (odometry) frame."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class Evaluation:
    """A success predicate's verdict and the numbers it was decided on (published in ``SceneStatus.detail``)."""

    success: bool
    detail: dict[str, float] = field(default_factory=dict)


class Scene(ABC):
    """Base of every task scene."""

    name: ClassVar[str]

    @abstractmethod
    def build(self, spec: mujoco.MjSpec) -> None:
        """Add the scene's bodies to ``spec`` (nominal poses; ``randomize`` moves them)."""

    def bind(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        """Look up ids in the compiled model."""

    @abstractmethod
    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        """Lay the scene out (mocap poses, free-body qpos) and return the robot's start pose."""

    @abstractmethod
    def evaluate(self, model: mujoco.MjModel, data: mujoco.MjData) -> Evaluation:
        """The task's success predicate on the current state."""


# --------------------------------------------------------------------------------------------- helpers


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])


def material(spec: mujoco.MjSpec, name: str, rgba: tuple[float, float, float, float], *, checker: bool = False) -> str:
    """A named material; ``checker`` adds a fine 2-tone texture (gives stereo matching something to match)."""
    mat = spec.add_material()
    mat.name = name
    mat.rgba = np.array(rgba)
    if checker:
        tex = spec.add_texture()
        tex.name = f"{name}_tex"
        tex.type = mujoco.mjtTexture.mjTEXTURE_2D
        tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
        tex.rgb1 = np.array(rgba[:3])
        tex.rgb2 = np.array(rgba[:3]) * 0.6
        tex.mark = mujoco.mjtMark.mjMARK_RANDOM
        tex.random = 0.05
        tex.markrgb = np.array([1.0, 1.0, 1.0])
        tex.width = 256
        tex.height = 256
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        mat.texrepeat = np.array([4.0, 4.0])
        mat.texuniform = True
    return name


def add_box(
    body: mujoco.MjsBody,
    name: str,
    half: tuple[float, float, float],
    pos: tuple[float, float, float],
    mat: str,
    *,
    mass: float | None = None,
    friction: float = 1.0,
) -> mujoco.MjsGeom:
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = np.array(half)
    g.pos = np.array(pos)
    g.material = mat
    g.contype = OBJECT_BITS
    g.conaffinity = OBJECT_BITS
    g.friction = np.array([friction, 0.005, 0.0001])
    g.condim = 4
    if mass is not None:
        g.mass = mass
    return g


def add_mocap(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody:
    """A kinematic (mocap) body: static for physics, placed by the layout."""
    b = spec.worldbody.add_body()
    b.name = name
    b.mocap = True
    return b


def add_table(spec: mujoco.MjSpec, name: str, half_top: tuple[float, float], height: float, mat: str) -> None:
    """A table as a mocap body whose origin is on the floor under the centre of its top."""
    b = add_mocap(spec, name)
    hx, hy = half_top
    t = 0.02
    add_box(b, f"{name}_top", (hx, hy, t), (0.0, 0.0, height - t), mat)
    leg = 0.025
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        add_box(
            b,
            f"{name}_leg{i}",
            (leg, leg, (height - 2 * t) / 2),
            (sx * (hx - leg), sy * (hy - leg), (height - 2 * t) / 2),
            mat,
        )


def body_id(model: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if i < 0:
        raise KeyError(f"scene body {name!r} not in the model")
    return i


def mocap_id(model: mujoco.MjModel, name: str) -> int:
    m = int(model.body_mocapid[body_id(model, name)])
    if m < 0:
        raise KeyError(f"scene body {name!r} is not a mocap body")
    return m


def free_qpos(model: mujoco.MjModel, body_name: str) -> int:
    """qpos address of a body's free joint."""
    b = body_id(model, body_name)
    j = int(model.body_jntadr[b])
    if j < 0 or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
        raise KeyError(f"scene body {body_name!r} has no free joint")
    return int(model.jnt_qposadr[j])


def set_mocap(data: mujoco.MjData, mid: int, pos: tuple[float, float, float], yaw: float) -> None:
    data.mocap_pos[mid] = pos
    data.mocap_quat[mid] = yaw_quat(yaw)


def set_free(data: mujoco.MjData, qadr: int, pos: tuple[float, float, float], yaw: float) -> None:
    data.qpos[qadr : qadr + 3] = pos
    data.qpos[qadr + 3 : qadr + 7] = yaw_quat(yaw)


def to_local(pos_world: np.ndarray, origin: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """A world point in the frame (origin, quat)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    return R.reshape(3, 3).T @ (np.asarray(pos_world) - np.asarray(origin))


def planar_yaw(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
