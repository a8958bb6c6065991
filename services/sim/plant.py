"""``SimPlant``: the simulated robot with no transport attached (physics, command handling, state, cameras).

The service wires it to zenoh; tests and closed-loop WBC tests use it in-process::

    plant = SimPlant(SimConfig(scene="laundry", seed=3))
    state = plant.state()                     # RobotState at plant.t_ns
    plant.step(command)                       # validate + apply a RobotCommand, advance one control step
    plant.apply(command, 0.01)                # the same, as common.robot_interface.Plant (with .state(t_ns))
    images = plant.capture("head")            # rendered images (+ "head_right" when stereo output is on)

Determinism: everything advances from ``reset(seed)`` on integer sim time; physics is single-threaded MuJoCo;
rendering never touches physics state; noise generators are seeded from the seed. The same seed and command
sequence give bit-identical states.

Commands pass the robot interface's gate (``common.robot_interface.CommandGate``: layout, clamping, slew limit
against the measured state, watchdog), exactly as on the driver. Joint targets go to position servos (with
``kv * dq`` velocity feed-forward); the servo reference moves linearly from the previous target to the new one
over the control step, so a target is reached at the end of the step as the RB-Y1's streamed joint commands do
with ``minimum_time`` = the period; the base-frame velocity goes through an acceleration-limited reference that
drives base-frame velocity servos (their forces act along the base's current axes, i.e. the command is rotated
into the world by the current yaw at every physics step), and gripper widths go to the finger servos.
Watchdog: when no valid command arrived for ``watchdog_s`` of sim time, joint and gripper targets are held and
the base reference ramps to zero under the acceleration limit; the next valid command ends the hold.
A ``mode="hold"`` command applies its joint and gripper targets but zeroes the base velocity and feed-forward.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TypeVar

import mujoco
import numpy as np

from common.errors import ModelError
from common.pointmap import depth_to_pointmap
from common.robot_interface import CheckedCommand, CommandGate, CommandLimits, Measured, SlewLimits
from common.robot_model import COMMAND_JOINTS, NameMap, velocity_limits
from common.schemas import Intrinsics, RobotCommand, RobotState
from common.stereo import StereoDepth
from services.sim.cameras import (
    CameraRenderer,
    RigCamera,
    T_base_camera_pose7,
    add_depth_noise,
    calibrated_rig,
    pinhole_intrinsics,
)
from services.sim.config import POSTURES, SimConfig
from services.sim.frames import CameraImages
from services.sim.model import HEAD_LEFT_CAM, HEAD_RIGHT_CAM, RobotIndex, build_robot_spec, tune_gains
from services.sim.render_profile import DecimationReport, apply_render_profile
from simscene import Scene, StartPose, make_scene
from tasks.scene_state import ROBOT_BASE, ROBOT_HEAD, ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, SceneState, Verdict

T = TypeVar("T")

log = logging.getLogger("hommi.sim.plant")

CAPTURE_CAMERAS = ("head", "wrist_left", "wrist_right")
_NEAR_M = 0.01
_FAR_M = 60.0


class ContactMonitor:
    """Robot-furniture and robot-object contacts, checked after every physics step.

    ``furniture_now`` / ``object_now``: any such contact during the last control step; ``collisions``: how many
    times since the reset a robot-furniture contact began (a control step with one after one without);
    ``collision_steps``: control steps with one."""

    def __init__(self, robot: frozenset[int], furniture: frozenset[int], ngeom: int | None = None) -> None:
        self.robot = robot
        self.furniture = furniture
        # per-geom lookup tables: ``update`` classifies a step's contacts with array indexing instead of a Python
        # loop over them (up to ~40 % of a physics step with the arms in contact)
        n = 1 + max([*robot, *furniture, -1]) if ngeom is None else ngeom
        self._robot = np.zeros(n, dtype=bool)
        self._robot[list(robot)] = True
        self._furn = np.zeros(n, dtype=bool)
        self._furn[list(furniture)] = True
        self.reset()

    def reset(self) -> None:
        self.collisions = 0
        self.collision_steps = 0
        self.furniture_now = False
        self.object_now = False
        self._furniture = False
        self._object = False
        self.last_pair: tuple[int, int] | None = None

    def update(self, data: mujoco.MjData) -> None:
        n = data.ncon
        if n == 0:
            return
        g = data.contact.geom[:n]
        g1, g2 = g[:, 0], g[:, 1]
        r1, r2 = self._robot[g1], self._robot[g2]
        mixed = r1 != r2  # robot-robot (never: no self-contacts) and scene-scene contacts are ignored
        if not mixed.any():
            return
        other = np.where(r1, g2, g1)
        furn = mixed & self._furn[other]
        if furn.any():
            self._furniture = True
            i = int(np.flatnonzero(furn)[-1])  # the last such contact, as the loop over contacts kept
            self.last_pair = (int(g1[i]), int(g2[i]))
        if (mixed & ~furn).any():
            self._object = True

    def end_step(self) -> None:
        if self._furniture:
            self.collision_steps += 1
            if not self.furniture_now:
                self.collisions += 1
        self.furniture_now, self.object_now = self._furniture, self._object
        self._furniture = self._object = False


def _ramp(v: list[float], target: list[float], limits: tuple[float, float]) -> list[float]:
    """One acceleration-limited step of the base reference ``v`` (vx, vy, wz) toward ``target``: the planar part
    moves at most ``limits[0]`` (along the difference), the yaw rate at most ``limits[1]``."""
    dx, dy = target[0] - v[0], target[1] - v[1]
    n = float(np.hypot(dx, dy))
    step, wstep = limits
    if n <= step:
        x, y = target[0], target[1]
    else:
        k = step / n
        x, y = v[0] + dx * k, v[1] + dy * k
    dw = target[2] - v[2]
    w = target[2] if abs(dw) <= wstep else v[2] + math.copysign(wstep, dw)
    return [x, y, w]


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A contiguous ascending index array as the equivalent slice (a cheaper assignment), else the array."""
    i = [int(x) for x in index]
    if i and i == list(range(i[0], i[0] + len(i))):
        return slice(i[0], i[0] + len(i))
    return index


@dataclass(frozen=True)
class BaseReference:
    """The base's velocity reference (base frame) after the acceleration limit."""

    vx: float
    vy: float
    wz: float


class SimPlant:
    """The simulated RB-Y1M in its scene. Not thread-safe: use it from one thread.

    Cameras render on a thread of their own (it owns the GL contexts): ``capture`` waits for the images,
    ``capture_async`` hands back a future and lets physics go on meanwhile. A capture renders a copy of the state
    taken when it was asked for (``mj_copyData``), and captures run one at a time in the order they were asked
    for (each capture's depth noise is seeded by seed, camera and capture number), so the images are the same
    either way.
    """

    def __init__(self, cfg: SimConfig, *, scene: Scene | None = None) -> None:
        self.cfg = cfg
        spec, self.names = build_robot_spec(cfg)
        self.scene = scene if scene is not None else make_scene(cfg.scene)
        self.scene.build(spec)
        self.scene.physics_options(spec)
        self.decimation: DecimationReport = apply_render_profile(spec, cfg.render_profile, cfg.cache_dir, cfg.floor)
        try:
            self.model = spec.compile()
        except Exception as e:
            raise ModelError(f"cannot compile the sim model (scene {self.scene.name!r}): {e}") from e
        self.spec = spec
        extent = float(self.model.stat.extent)
        self.model.vis.map.znear = _NEAR_M / extent
        self.model.vis.map.zfar = _FAR_M / extent
        self.data = mujoco.MjData(self.model)
        self.idx = RobotIndex.build(self.model, self.names)
        self.scene.bind(self.model)
        self.scene.bind_state(self.model)
        robot = set(int(b) for b in self.idx.robot_bodies)
        self._robot_geoms = frozenset(g for g in range(self.model.ngeom) if int(self.model.geom_bodyid[g]) in robot)
        self.contacts = ContactMonitor(self._robot_geoms, self.scene.furniture_geoms, self.model.ngeom)
        self.limits = self._limits(cfg)
        self.physics_dt_ns = round(cfg.physics_dt * 1e9)
        self.control_dt_ns = cfg.substeps * self.physics_dt_ns
        self.counters: dict[str, int] = {}
        self.gate = CommandGate(
            self.limits,
            SlewLimits.for_robot(cfg.control_dt) if cfg.joints.slew_limit else None,
            round(cfg.watchdog_s * 1e9),
            counters=self.counters,
        )
        self._renderer: CameraRenderer | None = None
        self._stereo: StereoDepth | None = None
        self._render_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-render")
        self._snapshots: list[mujoco.MjData] = []  # free state copies for captures in flight
        self._snap_lock = threading.Lock()
        self._closed = False
        self.rig: dict[str, RigCamera] | None = calibrated_rig(cfg.calibration) if cfg.calibration else None
        self._q0 = self._initial_q()
        self.reset()
        # Gains from the start posture with the base at the origin: the same for every seed (the mass matrix of
        # a yawed base differs in the last bits), so an episode after a reset equals a fresh sim of its seed.
        self.data.qpos[self.idx.base_qpos] = 0.0
        mujoco.mj_forward(self.model, self.data)
        inertia = tune_gains(self.model, self.data, self.idx, cfg)
        self._kv = -self.model.actuator_biasprm[self.idx.joint_act, 2] + self.model.dof_damping[self.idx.dof]
        self._base_mass = float(inertia[self.idx.base_dof[0]])
        self._yaw_qpos = int(self.idx.base_qpos[2])
        self._base_dof_x, self._base_dof_y = int(self.idx.base_dof[0]), int(self.idx.base_dof[1])
        self._base_act_slice = _as_slice(self.idx.base_act)
        self._joint_act_slice = _as_slice(self.idx.joint_act)
        self.reset(self.seed)

    # ------------------------------------------------------------------------------------------ set-up
    def _limits(self, cfg: SimConfig) -> CommandLimits:
        lo = self.idx.q_lo.copy()
        hi = self.idx.q_hi.copy()
        for name, (a, b) in cfg.joints.limits.items():
            i = COMMAND_JOINTS.index(name)
            lo[i] = max(lo[i], a)
            hi[i] = min(hi[i], b)
            if lo[i] > hi[i]:
                raise ModelError(f"joint limit override for {name!r} ({a}, {b}) leaves no range inside the model's")
        return CommandLimits(
            q_lo=lo,
            q_hi=hi,
            dq_max=velocity_limits(),
            lin_vel_max=cfg.base.max_lin_vel,
            ang_vel_max=cfg.base.max_ang_vel,
            width_min=cfg.gripper.width_min,
            width_max=cfg.gripper.width_max,
        )

    @property
    def initial_q(self) -> np.ndarray:
        """The start posture (COMMAND_JOINTS order, within limits)."""
        return self._q0.copy()

    def _initial_q(self) -> np.ndarray:
        q = np.zeros(len(COMMAND_JOINTS))
        j = self.cfg.joints
        for name, deg in (POSTURES[j.initial_posture] | j.initial_deg).items():
            q[COMMAND_JOINTS.index(name)] = math.radians(deg)
        return np.clip(q, self.limits.q_lo, self.limits.q_hi)

    def reset(self, seed: int | None = None, t_ns: int | None = None) -> StartPose:
        """Back to the start: posture, gripper widths, a fresh seeded scene layout, time ``start_time_s``.

        With ``t_ns`` (a new episode of a running sim) time continues at ``t_ns`` instead and the service
        counters are kept; everything else, the contact monitor included, starts over."""
        self.seed = self.cfg.seed if seed is None else seed
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.idx.qpos] = self._q0
        self._set_finger_qpos(np.full(2, self.cfg.gripper.initial_width))
        start = self.scene.randomize(m, d, np.random.default_rng([self.seed, 0]))
        d.qpos[self.idx.base_qpos] = (start.x, start.y, start.yaw)
        mujoco.mj_forward(m, d)
        self.start_pose = start
        self._captures = dict.fromkeys(CAPTURE_CAMERAS, 0)  # per camera: captures since reset (seeds its noise)
        self.t_ns = round(self.cfg.start_time_s * 1e9) if t_ns is None else t_ns
        self.contacts.reset()
        if t_ns is None:
            self.steps = 0
        self._q_target = self._q0.copy()
        self._q_ref = self._q0.copy()
        self._dq_ff = np.zeros(len(COMMAND_JOINTS))
        self._v_target = np.zeros(3)
        self._v_ref = np.zeros(3)
        self._w_target = np.full(2, self.cfg.gripper.initial_width)
        self._hold_cmd = False
        if t_ns is None:
            self.counters.clear()
        self.gate.reset(self.t_ns)
        self._write_ctrl()
        self.initial_state = self.scene_state()
        return start

    def _set_finger_qpos(self, widths: np.ndarray) -> None:
        for side in range(2):
            q1, q2 = self.idx.finger_qpos[side]
            half = 0.5 * widths[side]
            for adr in (q1, q2):
                j = int(np.flatnonzero(self.model.jnt_qposadr == adr)[0])
                sign = 1.0 if self.model.jnt_range[j].sum() > 0 else -1.0
                self.data.qpos[adr] = sign * half

    # ------------------------------------------------------------------------------------------ commands
    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] = self.counters.get(name, 0) + n

    def apply_command(self, cmd: RobotCommand) -> CheckedCommand | None:
        """Pass a command through the gate (layout, clamping, slew limit against the measured state) and take
        it over; ``None`` (counted) if its layout is refused."""
        c = self.gate.accept(cmd, Measured(self.q(), self.base_velocity()), self.t_ns)
        if c is None:
            if self.counters["command_rejected_layout"] <= 5:
                log.warning("command rejected", extra={"error": self.gate.last_reject})
            return None
        self._q_target = c.q
        self._w_target = c.gripper_widths
        self._hold_cmd = c.hold
        self._dq_ff = c.dq
        self._v_target = c.base_velocity
        return c

    @property
    def last_command(self) -> CheckedCommand | None:
        return self.gate.last

    @property
    def last_reject(self) -> str:
        return self.gate.last_reject

    @property
    def holding(self) -> bool:
        """Watchdog hold or a commanded hold is in effect."""
        return self.gate.holding or self._hold_cmd

    @property
    def watchdog_active(self) -> bool:
        return self.gate.holding

    def _check_watchdog(self) -> None:
        if self.gate.poll(self.t_ns):
            self._v_target = np.zeros(3)
            self._dq_ff = np.zeros(len(COMMAND_JOINTS))
            log.info("watchdog hold", extra={"t_ns": self.t_ns, "since_ns": self.gate.watchdog.last_ns})

    def _write_ctrl(self) -> None:
        d, idx = self.data, self.idx
        d.ctrl[idx.joint_act] = self._q_ref
        d.ctrl[idx.finger_act] = idx.finger_sign * 0.5 * self._w_target

    def _ramp_steps(self, dt: float) -> tuple[float, float]:
        """How far the base reference may move in ``dt``: (planar speed, yaw rate) under the acceleration limits."""
        return self.cfg.base.max_lin_acc * dt, self.cfg.base.max_ang_acc * dt

    def _apply_feed_forward(self, vx: float, vy: float, wz: float) -> None:
        """Centripetal force of the reference motion ``(vx, vy, wz)``, ``m (w x v)`` in the base frame: like a
        wheeled base's kinematic velocity control, turning while translating needs no tracking error (no drift on
        arcs). (Feeding the ramp's acceleration forward too would overshoot: the compliant arms lag the base.)"""
        fx = -self._base_mass * wz * vy
        fy = self._base_mass * wz * vx
        yaw = float(self.data.qpos[self._yaw_qpos])
        c, s = math.cos(yaw), math.sin(yaw)
        f = self.data.qfrc_applied
        f[self._base_dof_x] = c * fx - s * fy
        f[self._base_dof_y] = s * fx + c * fy

    # ------------------------------------------------------------------------------------------ stepping
    def step(self, command: RobotCommand | None = None, dt: float | None = None) -> None:
        """Apply ``command`` (if any), then advance ``dt`` seconds (default ``control_dt``) of physics."""
        if command is not None:
            self.apply_command(command)
        n = self.cfg.substeps if dt is None else round(dt / self.cfg.physics_dt)
        if n < 1 or (dt is not None and abs(n * self.cfg.physics_dt - dt) > 1e-9):
            raise ValueError(f"dt {dt} must be a positive multiple of physics_dt {self.cfg.physics_dt}")
        self._check_watchdog()
        self._write_ctrl()
        m, d, idx = self.model, self.data, self.idx
        d.qfrc_applied[idx.dof] = self._kv * self._dq_ff
        q_start = self._q_ref
        step_q = self._q_target - q_start if self.cfg.joints.interpolate else None
        # The base reference as Python floats through the substeps (the same float64 arithmetic as on the array,
        # without a dozen small-array operations per physics step); written back to ``_v_ref`` at the end.
        v = self._v_ref.tolist()
        target = self._v_target.tolist()
        limits = self._ramp_steps(self.cfg.physics_dt)
        ctrl, joint_act, base_act = d.ctrl, self._joint_act_slice, self._base_act_slice
        contacts = self.contacts
        for i in range(n):
            if step_q is not None:  # reach the target at the end of the step (RB-Y1: minimum_time = period)
                ctrl[joint_act] = q_start + step_q * ((i + 1) / n)
            v = _ramp(v, target, limits)
            self._apply_feed_forward(*v)
            ctrl[base_act] = v  # base-frame servos (site transmission on the base)
            mujoco.mj_step(m, d)
            contacts.update(d)
        self._v_ref[:] = v
        self._q_ref = self._q_target.copy()
        d.ctrl[idx.joint_act] = self._q_ref
        self.t_ns += n * self.physics_dt_ns
        self.steps += 1
        self.contacts.end_step()

    def apply(self, command: RobotCommand, dt_s: float) -> None:
        """``common.robot_interface.Plant`` protocol: apply ``command`` and advance ``dt_s`` seconds."""
        self.step(command, dt_s)

    def set_time(self, t_ns: int) -> None:
        """Re-anchor sim time (wall mode: start at the host clock, or skip ahead after falling behind).

        The jump is invisible to the watchdog, which counts sim time only."""
        self.gate.watchdog.shift(t_ns - self.t_ns)
        self.t_ns = t_ns

    # ------------------------------------------------------------------------------------------ state
    @property
    def base_reference(self) -> BaseReference:
        return BaseReference(*map(float, self._v_ref))

    def _site_pose(self, site: int) -> np.ndarray:
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.data.site_xmat[site])
        if q[0] < 0:
            q = -q
        return np.concatenate([self.data.site_xpos[site], q])

    def base_pose(self) -> np.ndarray:
        d = self.data
        b = self.idx.base_body
        q = d.xquat[b].copy()
        if q[0] < 0:
            q = -q
        return np.concatenate([d.xpos[b], q / np.linalg.norm(q)])

    def base_velocity(self) -> np.ndarray:
        """(vx, vy, wz) in the base frame."""
        d, idx = self.data, self.idx
        yaw = d.qpos[idx.base_qpos[2]]
        vxw, vyw, wz = d.qvel[idx.base_dof]
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * vxw + s * vyw, -s * vxw + c * vyw, wz])

    def gripper_widths(self) -> np.ndarray:
        q = self.data.qpos[self.idx.finger_qpos]
        return np.abs(q).sum(axis=1)

    def q(self) -> np.ndarray:
        return self.data.qpos[self.idx.qpos].copy()

    def state(self, t_ns: int | None = None, *, seq: int = 0) -> RobotState:
        """The measured state now (at ``plant.t_ns``), joints in COMMAND_JOINTS order; ``t_ns`` only overrides
        the stamp. ``state(t_ns)`` + ``apply(command, dt_s)`` is ``common.robot_interface.Plant``'s protocol."""
        d, idx = self.data, self.idx
        return RobotState(
            seq=seq,
            capture_ns=self.t_ns if t_ns is None else t_ns,
            joint_names=COMMAND_JOINTS,
            q=d.qpos[idx.qpos].copy(),
            dq=d.qvel[idx.dof].copy(),
            base_pose=self.base_pose(),
            base_velocity=self.base_velocity(),
            ee_left=self._site_pose(idx.tcp_sites[0]),
            ee_right=self._site_pose(idx.tcp_sites[1]),
            head_pose=self._site_pose(idx.head_site),
            gripper_widths=self.gripper_widths(),
            mode="hold" if self.holding else "ok",
        )

    def evaluate(self, state: SceneState | None = None) -> Verdict:
        """The task's success predicate on ``state`` (default: ``scene_state()`` now; never succeeds without a
        task). A caller that has the scene state of this instant passes it instead of having it read again."""
        task = self.scene.task
        if task is None:
            return Verdict(False, {})
        return task.success(self.scene_state() if state is None else state)

    def scene_state(self) -> SceneState:
        """The scene's state (``Scene.state``) plus the robot's base, TCP and head poses (privileged ground
        truth in the world = odometry frame)."""
        st = self.scene.state(self.model, self.data)
        idx = self.idx
        robot = {
            ROBOT_BASE: self.base_pose(),
            ROBOT_TCP_LEFT: self._site_pose(idx.tcp_sites[0]),
            ROBOT_TCP_RIGHT: self._site_pose(idx.tcp_sites[1]),
            ROBOT_HEAD: self._site_pose(idx.head_site),
        }
        return SceneState(st.poses | robot, st.joints, st.speeds)

    # ------------------------------------------------------------------------------------------ cameras
    @property
    def renderer(self) -> CameraRenderer:
        """The GL renderer; only used on the render thread (``on_render_thread``: its GL context is current there)."""
        if self._renderer is None:
            self._renderer = CameraRenderer(self.model, self.cfg.render_profile)
        return self._renderer

    def on_render_thread(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` on the render thread and return its result (tools that use ``renderer`` directly)."""
        return self._render_pool.submit(fn).result()

    def render_size(self, camera: str) -> tuple[int, int]:
        """(width, height) a camera is rendered at (the calibrated view's content rows, or the config's size)."""
        if self.rig is not None:
            return self.rig[camera].width, self.rig[camera].height
        c = getattr(self.cfg.cameras, "head" if camera == HEAD_RIGHT_CAM else camera)
        return c.width, c.height

    def intrinsics(self, camera: str) -> Intrinsics:
        """What a camera's published frames carry (letterboxed view with a calibration file)."""
        if self.rig is not None:
            return self.rig[camera].intrinsics()
        c = getattr(self.cfg.cameras, "head" if camera == HEAD_RIGHT_CAM else camera)
        return pinhole_intrinsics(c.width, c.height, c.fovy_deg)

    def _letterbox(self, camera: str, a: np.ndarray | None) -> np.ndarray | None:
        return a if self.rig is None or a is None else self.rig[camera].letterbox(a)

    def stereo(self) -> StereoDepth:
        if self._stereo is None:
            h = self.cfg.cameras.head
            w, hh = self.render_size(HEAD_LEFT_CAM)
            fx = pinhole_intrinsics(w, hh, self.rig[HEAD_LEFT_CAM].fovy_deg if self.rig else h.fovy_deg).fx
            s = self.cfg.stereo
            baseline = s.baseline_m
            if self.rig is not None:
                d = self.rig[HEAD_RIGHT_CAM].T_body_camera[:3, 3] - self.rig[HEAD_LEFT_CAM].T_body_camera[:3, 3]
                baseline = float(np.linalg.norm(d))
            self._stereo = StereoDepth(
                fx,
                baseline,
                num_disparities=s.num_disparities,
                block_size=s.block_size,
                max_depth_m=h.max_depth_m,
            )
        return self._stereo

    def warm_up(self) -> None:
        """Create every renderer (GL context, texture upload: up to ~2 s) and the stereo matcher now, without
        touching state or seeded noise, so the first real capture is as fast as the others."""
        self._render_pool.submit(self._warm_up).result()

    def _warm_up(self) -> None:
        for cam in CAPTURE_CAMERAS:
            c = getattr(self.cfg.cameras, cam)
            if c.enabled:
                self.renderer.render(self.data, cam, *self.render_size(cam), rgb=True, depth=True)
        if self.cfg.stereo.depth_source == "sgbm" or self.cfg.stereo.publish_right:
            self.renderer.render(self.data, HEAD_RIGHT_CAM, *self.render_size(HEAD_RIGHT_CAM), rgb=True)
            self.stereo()

    def capture_kinds(self, camera: str) -> dict[str, tuple[str, ...]]:
        """Published streams per camera id of one capture of ``camera``."""
        c = getattr(self.cfg.cameras, camera)
        out = {camera: tuple(c.streams)}
        if camera == HEAD_LEFT_CAM and self.cfg.stereo.publish_right:
            out[HEAD_RIGHT_CAM] = ("rgb",)
        return out

    def capture(self, camera: str) -> list[CameraImages]:
        """Render one capture of ``camera`` ('head', 'wrist_left', 'wrist_right') at the current state.

        The head capture also yields 'head_right' when ``stereo.publish_right`` is on; with
        ``stereo.depth_source == 'sgbm'`` the head depth comes from matching the pair.
        """
        return self.capture_async([camera]).result()[camera]

    def capture_async(
        self, cameras: list[str], streams: dict[str, set[str]] | None = None
    ) -> Future[dict[str, list[CameraImages]]]:
        """Render a capture of each of ``cameras`` at the current state on the render thread; the future gives
        ``camera -> images`` as ``capture`` returns them. ``streams`` limits a camera's configured streams to
        those somebody wants (a depth buffer nobody needs is not rendered, a pointmap not computed)."""
        for camera in cameras:
            if camera not in CAPTURE_CAMERAS:
                raise ValueError(f"unknown camera {camera!r}; valid: {', '.join(CAPTURE_CAMERAS)}")
        with self._snap_lock:
            snap = self._snapshots.pop() if self._snapshots else mujoco.MjData(self.model)
        mujoco.mj_copyData(snap, self.model, self.data)
        counts = {}
        for cam in cameras:
            counts[cam] = self._captures[cam]
            self._captures[cam] += 1
        return self._render_pool.submit(self._render_captures, list(cameras), snap, streams, counts)

    def _render_captures(
        self, cameras: list[str], snap: mujoco.MjData, streams: dict[str, set[str]] | None, counts: dict[str, int]
    ) -> dict[str, list[CameraImages]]:
        try:
            return {
                cam: self._render_capture(cam, snap, None if streams is None else streams[cam], counts[cam])
                for cam in cameras
            }
        finally:
            with self._snap_lock:
                self._snapshots.append(snap)

    def _render_capture(self, camera: str, data: mujoco.MjData, only: set[str] | None, n: int) -> list[CameraImages]:
        """Render thread: capture ``n`` of ``camera`` from the state ``data`` (its streams, or those in ``only``).
        Its depth noise is seeded by (seed, camera, n), so what other captures rendered never changes it."""
        t0 = time.perf_counter()
        c = getattr(self.cfg.cameras, camera)
        want = set(c.streams) if only is None else set(c.streams) & only
        need_depth = bool(want & {"depth", "pointmap"})
        is_head = camera == HEAD_LEFT_CAM
        sgbm = is_head and need_depth and self.cfg.stereo.depth_source == "sgbm"
        right = is_head and (sgbm or self.cfg.stereo.publish_right)
        r = self.renderer
        left = r.render(
            data,
            camera,
            *self.render_size(camera),
            rgb=("rgb" in want) or sgbm,
            depth=need_depth and not sgbm,
            max_depth_m=c.max_depth_m,
        )
        K = self.intrinsics(camera)
        out = []
        depth = left.depth
        right_img = None
        if right:
            right_img = r.render(data, HEAD_RIGHT_CAM, *self.render_size(camera), rgb=True, depth=False).rgb
        if sgbm:
            if left.rgb is None or right_img is None:
                raise RuntimeError("SGBM needs both head images")
            depth = self.stereo().depth(left.rgb, right_img)
        if depth is not None:
            rng = np.random.default_rng([self.seed, 1, CAPTURE_CAMERAS.index(camera), n])
            depth = self._letterbox(camera, add_depth_noise(depth, c.depth_noise_std_m, rng))
        pointmap = None
        if "pointmap" in want and depth is not None:
            pointmap = depth_to_pointmap(depth, K)
        base = self.idx.base_body
        out.append(
            CameraImages(
                camera_id=camera,
                intrinsics=K,
                T_base_camera=T_base_camera_pose7(data, self.idx.cameras[camera], base),
                rgb=self._letterbox(camera, left.rgb) if "rgb" in want else None,
                depth=depth if "depth" in want else None,
                pointmap=pointmap,
                render_ms=(time.perf_counter() - t0) * 1e3,  # the whole capture: renders, matching, noise
            )
        )
        if right_img is not None and self.cfg.stereo.publish_right:
            out.append(
                CameraImages(
                    camera_id=HEAD_RIGHT_CAM,
                    intrinsics=K,
                    T_base_camera=T_base_camera_pose7(data, self.idx.cameras[HEAD_RIGHT_CAM], base),
                    rgb=self._letterbox(HEAD_RIGHT_CAM, right_img),
                )
            )
        return out

    # ------------------------------------------------------------------------------------------ scripting
    def set_joint_positions(self, q: dict[str, float]) -> None:
        """Teleport joints (tests, scripted states) and make them the current targets."""
        for name, v in q.items():
            i = COMMAND_JOINTS.index(name)
            self.data.qpos[self.idx.qpos[i]] = v
            self._q_target[i] = v
            self._q_ref[i] = v
        self.data.qvel[self.idx.dof] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def set_base_pose(self, x: float, y: float, yaw: float) -> None:
        self.data.qpos[self.idx.base_qpos] = (x, y, yaw)
        self.data.qvel[self.idx.base_dof] = 0.0
        mujoco.mj_forward(self.model, self.data)

    @property
    def name_map(self) -> NameMap:
        return self.names

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._render_pool.submit(self._close_renderer).result()
        self._render_pool.shutdown(wait=True)

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
