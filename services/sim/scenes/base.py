"""What a task scene is: bodies added to the robot's spec, a seeded layout, the scene's state and its success
predicate, in MuJoCo. Layouts, dimensions, predicates and the expert are the task's (``tasks.<name>``); a scene
only builds and reads the bodies.

A scene builds its bodies once (``build``), binds to the compiled model (``bind``), lays itself out from a seeded
generator at every reset (``randomize``: furniture are mocap bodies, so a new layout needs no recompile), reports
its state (``state``: furniture and object poses, object joints, all in the world = odometry frame) and evaluates
the task's predicate on it (``evaluate``). Scene objects collide with the robot, the floor and each other
(``model.OBJECT_BITS``); ``furniture_geoms`` are the geoms the robot must never touch (counted by the plant).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from types import ModuleType
from typing import ClassVar

import mujoco
import numpy as np

from services.sim.model import OBJECT_BITS
from tasks.scene_state import SceneState


@dataclass(frozen=True)
class StartPose:
    """Robot base start pose in the world (odometry) frame."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


class Scene(ABC):
    """Base of every task scene."""

    name: ClassVar[str]
    #: The task module (``tasks.<name>``: ``success(SceneState)``, ``expert_plan``, ...); None = no task.
    task: ClassVar[ModuleType | None] = None
    #: Bodies the robot must not touch (mocap furniture), by name; also reported in ``state``.
    furniture: ClassVar[tuple[str, ...]] = ()
    #: World geoms the robot must not touch, by name prefix (walls).
    furniture_geom_prefixes: ClassVar[tuple[str, ...]] = ()
    #: Manipulated objects: state name -> body name.
    objects: ClassVar[dict[str, str]] = {}
    #: Object joints reported in ``state``: state name -> joint name.
    joints: ClassVar[dict[str, str]] = {}
    #: Elliptic friction cones and impratio 10, so static friction holds a pinched object (MuJoCo's default soft
    #: contacts let a pinched 1 kg box creep out of the fingers, ~1 mm/s at 100 N grip, measured). Off for the
    #: tablescape mat, whose knobs must pivot in the pinch.
    hard_grasp: ClassVar[bool] = True

    def physics_options(self, spec: mujoco.MjSpec) -> None:
        """The scene's solver options (``hard_grasp``), applied after ``build``."""
        if self.hard_grasp:
            spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
            spec.option.impratio = 10.0

    @abstractmethod
    def build(self, spec: mujoco.MjSpec) -> None:
        """Add the scene's bodies to ``spec`` (nominal poses; ``randomize`` moves them)."""

    def bind(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        """Look up ids in the compiled model."""

    @abstractmethod
    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        """Lay the scene out (mocap poses, free-body qpos) and return the robot's start pose."""

    def bind_state(self, model: mujoco.MjModel) -> None:
        """Ids of everything ``state`` and ``furniture_geoms`` read (called by the plant after ``bind``)."""
        names = {n: n for n in self.furniture} | self.objects
        self._state_bodies = {k: body_id(model, b) for k, b in names.items()}
        self._state_joints = {}
        for k, j in self.joints.items():
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            if jid < 0:
                raise KeyError(f"scene joint {j!r} not in the model")
            self._state_joints[k] = int(model.jnt_qposadr[jid])
        furniture_bodies = {body_id(model, b) for b in self.furniture}
        self._furniture_geoms = frozenset(
            g
            for g in range(model.ngeom)
            if int(model.geom_bodyid[g]) in furniture_bodies
            or any((model.geom(g).name or "").startswith(p) for p in self.furniture_geom_prefixes)
        )

    @property
    def furniture_geoms(self) -> frozenset[int]:
        return self._furniture_geoms

    def state(self, model: mujoco.MjModel, data: mujoco.MjData) -> SceneState:
        """Furniture and object poses (world frame) and object joints, now."""
        poses = {}
        for k, b in self._state_bodies.items():
            q = data.xquat[b].copy()
            poses[k] = np.concatenate([data.xpos[b], q if q[0] >= 0 else -q])
        speeds = {}
        for k in self.objects:
            b = self._state_bodies[k]
            j = int(model.body_jntadr[b])
            if j >= 0 and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                d = int(model.jnt_dofadr[j])
                speeds[k] = float(np.linalg.norm(data.qvel[d : d + 3]))
            else:  # a body on a hinge (the mat's top panel): linear velocity of its frame, from the last forward pass
                v = np.zeros(6)
                mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, v, 0)
                speeds[k] = float(np.linalg.norm(v[3:]))
        return SceneState(poses, {k: float(data.qpos[a]) for k, a in self._state_joints.items()}, speeds)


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
    torsional: float = 0.005,
) -> mujoco.MjsGeom:
    """A box geom of a scene body; ``torsional`` is MuJoCo's torsional friction (m: torque per normal force)."""
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = np.array(half)
    g.pos = np.array(pos)
    g.material = mat
    g.contype = OBJECT_BITS
    g.conaffinity = OBJECT_BITS
    g.friction = np.array([friction, torsional, 0.0001])
    g.condim = 4
    if mass is not None:
        g.mass = mass
    return g


#: Torsional friction of the grasp features (cloth folds, box flaps): a pinch's contact patch resists turning
#: about the fingers' axis (torque = this x normal force; 2 cm, a rubber pad on cardboard or folded cloth). The
#: default 5 mm let a 1 kg box swing out of a two-point pinch while the robot drove.
PINCH_TORSIONAL = 0.02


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
