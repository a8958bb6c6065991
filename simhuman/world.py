"""The simulated human's MuJoCo world: the task's scene bodies and the human rig in a floor-and-light world, no
robot; physics options as the robot sim's; renderers for the phones' cameras.

A task scene is anything with the robot sim's scene interface (``build(spec)``, ``bind(model)``,
``randomize(model, data, rng) -> start pose``, ``bind_state(model)``, ``state(model, data) -> SceneState``), so
the sim and the demo generator lay out and judge the same physical task.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np

from common.geometry import mat_to_quat
from simhuman import mjcf
from simhuman.rig import GRIPPERS, CameraSizes, CapRig, GripperRig
from simscene.bits import FLOOR_BITS

#: Physics as the robot sim's (services/sim/model.py ``build_robot_spec``).
PHYSICS_DT_S = 0.002


class TaskScene(Protocol):
    """The robot sim's scene interface (simscene/base.py ``Scene``)."""

    name: str

    def build(self, spec: mujoco.MjSpec) -> None: ...
    def bind(self, model: mujoco.MjModel) -> None: ...
    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> Any: ...
    def bind_state(self, model: mujoco.MjModel) -> None: ...
    def state(self, model: mujoco.MjModel, data: mujoco.MjData) -> Any: ...


def base_spec(sizes: CameraSizes, elliptic: bool = True) -> mujoco.MjSpec:
    """Floor, light and physics options of the robot sim's world, without the robot.

    ``elliptic``: elliptic friction cones with ``impratio`` 10 (the robot sim uses MuJoCo's default pyramidal
    cone). With the soft pyramidal cone a cloth pinched at two folds creeps around the pinch line like a hinge
    (60 deg over 15 s of carrying, measured) and hits the bin's rim when lowered; a real pinch does not creep.
    """
    spec = mujoco.MjSpec()
    spec.option.timestep = PHYSICS_DT_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = 50
    spec.option.tolerance = 1e-8
    if elliptic:
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
    w = max(sizes.head_main[0], sizes.wrist_main[0], sizes.ultrawide[0], sizes.depth[0])
    h = max(sizes.head_main[1], sizes.wrist_main[1], sizes.ultrawide[1], sizes.depth[1])
    spec.visual.global_.offwidth = w
    spec.visual.global_.offheight = h
    # clipping planes: near 1 cm (the finger tags sit 10 cm from the ultrawide, the fingers closer to the main
    # camera), far 30 m; MuJoCo scales both by the model extent, fixed here (the 40 m floor box would make it ~28 m)
    spec.stat.extent = 2.0
    spec.visual.map.znear = 0.005
    spec.visual.map.zfar = 15.0
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 0
    tex = spec.add_texture()
    tex.name = "floor"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1 = np.array([0.2, 0.3, 0.4])
    tex.rgb2 = np.array([0.1, 0.15, 0.2])
    tex.width = tex.height = 512
    mat = spec.add_material()
    mat.name = "floor"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
    mat.texrepeat = np.array([1.0, 1.0])
    mat.texuniform = True
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = np.array([0.0, 0.0, 0.25])
    floor.material = "floor"
    floor.contype = floor.conaffinity = FLOOR_BITS
    floor.group = 3  # hidden from the cameras (Mesa draws infinite planes slowly): a visual box draws it
    vis = spec.worldbody.add_geom()
    vis.name = "floor_visual"
    vis.type = mujoco.mjtGeom.mjGEOM_BOX
    vis.size = np.array([20.0, 20.0, 0.001])
    vis.pos = np.array([0.0, 0.0, -0.001])
    vis.material = "floor"
    vis.contype = vis.conaffinity = 0
    light = spec.worldbody.add_light()
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.diffuse = np.array([0.8, 0.8, 0.8])
    light.specular = np.array([0.0, 0.0, 0.0])
    light.pos = np.array([0.0, 0.0, 5.0])
    light.dir = np.array([0.0, 0.0, -1.0])
    light.castshadow = False
    return spec


@dataclass
class World:
    """A compiled scene + rig with the ids the recorder drives and reads."""

    model: mujoco.MjModel
    data: mujoco.MjData
    scene: TaskScene
    gripper_mocap: dict[str, int]  # the hands' targets
    gripper_body: dict[str, int]  # the grippers themselves (free bodies)
    gripper_qpos: dict[str, int]  # their free joints' qpos addresses
    cap_mocap: int
    finger_qpos: dict[str, tuple[int, int]]
    finger_act: dict[str, tuple[int, int]]
    cameras: dict[str, int]
    rig: GripperRig
    sizes: CameraSizes
    _renderers: dict[tuple[int, int, bool], mujoco.Renderer] = field(default_factory=dict)

    @staticmethod
    def build(scene: TaskScene, rig: GripperRig, cap: CapRig, sizes: CameraSizes, elliptic: bool = True) -> World:
        spec = base_spec(sizes, elliptic)
        scene.build(spec)
        names = mjcf.add_rig(spec, rig, cap, sizes)
        model = spec.compile()
        data = mujoco.MjData(model)
        scene.bind(model)
        scene.bind_state(model)

        def mocap(body: str) -> int:
            b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
            return int(model.body_mocapid[b])

        def qadr(j: str) -> int:
            return int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)])

        def act(a: str) -> int:
            return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a))

        return World(
            model=model,
            data=data,
            scene=scene,
            gripper_mocap={s: mocap(mjcf.gripper_target(s)) for s in GRIPPERS},
            gripper_body={
                s: int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b)) for s, b in names.grippers.items()
            },
            gripper_qpos={s: qadr(f"{b}_free") for s, b in names.grippers.items()},
            cap_mocap=mocap(names.cap),
            finger_qpos={s: (qadr(mjcf.finger_joint(s, 0)), qadr(mjcf.finger_joint(s, 1))) for s in GRIPPERS},
            finger_act={s: (act(mjcf.finger_actuator(s, 0)), act(mjcf.finger_actuator(s, 1))) for s in GRIPPERS},
            cameras={c: int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c)) for c in names.cameras},
            rig=rig,
            sizes=sizes,
        )

    # ------------------------------------------------------------------------------------------ drive

    def set_gripper(self, side: str, T: np.ndarray, opening_m: float) -> None:
        """Place a gripper (our TCP pose, world) and command its opening (m, clipped to the gripper's range)."""
        m = self.gripper_mocap[side]
        self.data.mocap_pos[m] = T[:3, 3]
        self.data.mocap_quat[m] = mat_to_quat(T[:3, :3])
        q = float(np.clip(opening_m, 0.0, self.rig.max_opening_m)) / 2
        for a in self.finger_act[side]:
            self.data.ctrl[a] = q

    def place_gripper(self, side: str, T: np.ndarray) -> None:
        """Put a gripper and its target at ``T`` at rest (initial state, before any physics)."""
        a = self.gripper_qpos[side]
        self.data.qpos[a : a + 3] = T[:3, 3]
        self.data.qpos[a + 3 : a + 7] = mat_to_quat(T[:3, :3])
        self.data.qvel[self.model.jnt_dofadr[self.model.body_jntadr[self.gripper_body[side]]] :][:6] = 0.0
        m = self.gripper_mocap[side]
        self.data.mocap_pos[m] = T[:3, 3]
        self.data.mocap_quat[m] = mat_to_quat(T[:3, :3])

    def gripper_pose(self, side: str) -> np.ndarray:
        """Where the gripper (our TCP) is now (after ``forward``)."""
        b = self.gripper_body[side]
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[b].reshape(3, 3)
        T[:3, 3] = self.data.xpos[b]
        return T

    def set_cap(self, T_I: np.ndarray) -> None:
        self.data.mocap_pos[self.cap_mocap] = T_I[:3, 3]
        self.data.mocap_quat[self.cap_mocap] = mat_to_quat(T_I[:3, :3])

    def opening(self, side: str) -> float:
        a, b = self.finger_qpos[side]
        return float(self.data.qpos[a] + self.data.qpos[b])

    def hold_fingers(self, side: str, opening_m: float) -> None:
        """Set the fingers' joints directly (initial state, before any physics)."""
        q = float(np.clip(opening_m, 0.0, self.rig.max_opening_m)) / 2
        for adr, a in zip(self.finger_qpos[side], self.finger_act[side], strict=True):
            self.data.qpos[adr] = q
            self.data.ctrl[a] = q

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    # ------------------------------------------------------------------------------------------ render

    def _renderer(self, size: tuple[int, int], depth: bool) -> mujoco.Renderer:
        key = (size[0], size[1], depth)
        r = self._renderers.get(key)
        if r is None:
            r = mujoco.Renderer(self.model, height=size[1], width=size[0])
            if depth:
                r.enable_depth_rendering()
            self._renderers[key] = r
        return r

    def _option(self) -> mujoco.MjvOption:
        opt = mujoco.MjvOption()
        opt.geomgroup[3] = 0  # collision-only planes
        return opt

    def render_rgb(self, camera: str, size: tuple[int, int]) -> np.ndarray:
        r = self._renderer(size, False)
        r.update_scene(self.data, camera=self.cameras[camera], scene_option=self._option())
        _flags(r)
        return r.render()

    def render_depth(self, camera: str, size: tuple[int, int]) -> np.ndarray:
        """z-depth (m) along the camera's optical axis, float32 (tested against a plane)."""
        r = self._renderer(size, True)
        r.update_scene(self.data, camera=self.cameras[camera], scene_option=self._option())
        _flags(r)
        return r.render().astype(np.float32)

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def _flags(r: mujoco.Renderer) -> None:
    sc = r.scene
    for f in (
        mujoco.mjtRndFlag.mjRND_SHADOW,
        mujoco.mjtRndFlag.mjRND_REFLECTION,
        mujoco.mjtRndFlag.mjRND_SKYBOX,
        mujoco.mjtRndFlag.mjRND_FOG,
        mujoco.mjtRndFlag.mjRND_HAZE,
    ):
        sc.flags[f] = 0


__all__ = ["PHYSICS_DT_S", "TaskScene", "World", "base_spec"]
