"""A person performing a hand-eye plan: body, head and both hands over time (numpy only).

Input: the plan sampled on a time grid (``PlanSamples``: the task's virtual base, both TCP poses and the gaze
point in the world, the commanded openings). The person:

- **stands** ``stand_forward_m`` ahead of the plan's base (a person reaches farther forward than the robot's
  arms from its base) and walks its path; while walking the body **bobs** (vertical, at the step frequency) and
  **sways** sideways (half of it), in proportion to the walking speed;
- **starts** with a shared body sway of ``sync_sway_s`` before the task (what the ingest's clock-offset estimate
  correlates: all three phones move with the body), with the hands at the plan's start;
- **leans** forward from the hips, as little as lets both hands stay within reach of the shoulders
  (anthropometric ratios of the operator's height, Drillis & Contini), smoothed in time;
- **looks at what matters**: the cap camera's optical axis follows the plan's gaze point with a pursuit lag
  (first order, ``gaze_lag_s``), with a slow head jitter (``head_jitter_deg``, also in roll); the head turns and
  pitches freely (6-DoF, no robot neck limit: a person looks 90 deg sideways at a bin);
- **hands** follow the plan's TCP poses exactly, plus a small tremor and part of the walking bob.

Output (``HumanMotion``): our TCP poses of both grippers, the cap phone's ARKit camera pose, the commanded
openings, all on the input grid. Everything is seeded: the same seed gives the same motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hommi.data import conventions as cv
from simhuman.arkit import ou_process, rotvec_to_mat
from simhuman.rig import CapRig

#: Operators of the paper's data collection (m).
OPERATOR_HEIGHTS_M = (1.67, 1.82)


class Operator(BaseModel):
    """Body proportions from the height (Drillis & Contini segment ratios)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    height_m: float = Field(gt=1.3, lt=2.2, description="the operator's height (m)")

    @property
    def hip_z(self) -> float:
        return 0.53 * self.height_m

    @property
    def shoulder_z(self) -> float:
        return 0.818 * self.height_m

    @property
    def shoulder_half_width(self) -> float:
        return 0.13 * self.height_m

    @property
    def neck_z(self) -> float:
        """The head's pivot (upper neck)."""
        return 0.87 * self.height_m

    @property
    def reach_m(self) -> float:
        """Shoulder to the gripper's TCP with a comfortably bent arm: arm to the grip (0.4 H) plus the gripper
        (TCP 0.15 m ahead of the hand), at 90 % of full extension."""
        return 0.9 * 0.4 * self.height_m + 0.15


class MotionConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    stand_forward_m: float = Field(default=0.12, ge=-0.3, le=0.5, description="body ahead of the plan's base")
    sync_sway_s: float = Field(default=1.5, ge=0, le=5, description="shared body sway before the task")
    sync_sway_m: float = Field(default=0.04, ge=0, le=0.15, description="amplitude of that sway")
    step_hz: float = Field(default=1.8, gt=0, le=4, description="walking step frequency")
    bob_m: float = Field(default=0.012, ge=0, le=0.05, description="vertical bob at walking speed")
    walk_speed_mps: float = Field(default=0.3, gt=0, description="speed at which the bob is full")
    hand_bob_fraction: float = Field(default=0.4, ge=0, le=1, description="share of the bob the hands follow")
    hand_tremor_m: float = Field(default=0.0008, ge=0, le=0.01, description="slow hand tremor (per axis)")
    max_lean_deg: float = Field(default=45.0, ge=0, le=80, description="largest forward lean")
    lean_smooth_s: float = Field(default=0.3, gt=0, le=3, description="time constant of the lean")
    gaze_lag_s: float = Field(default=0.12, ge=0, le=1, description="head pursuit lag behind the gaze point")
    head_jitter_deg: float = Field(default=1.0, ge=0, le=10, description="slow head orientation jitter")
    head_jitter_tau_s: float = Field(default=0.6, gt=0, le=10, description="its time constant")


@dataclass(frozen=True)
class PlanSamples:
    """A hand-eye plan on a time grid ``t`` (s, from the recording start; the plan holds before its start)."""

    t: np.ndarray  # (n,)
    base: np.ndarray  # (n, 3) x, y, yaw of the plan's virtual base
    T_left: np.ndarray  # (n, 4, 4) our TCP, world
    T_right: np.ndarray
    look_at: np.ndarray  # (n, 3) world
    widths: np.ndarray  # (n, 2) commanded openings (m)
    phase: list[str]


@dataclass(frozen=True)
class HumanMotion:
    t: np.ndarray
    T_left: np.ndarray  # (n, 4, 4) our TCP, world
    T_right: np.ndarray
    T_cap_I: np.ndarray  # (n, 4, 4) the cap phone's main camera, ARKit axes, world
    widths: np.ndarray  # (n, 2)
    hip: np.ndarray  # (n, 3) for plots and checks
    lean_rad: np.ndarray  # (n,)
    phase: list[str]


def _rot_z(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*np.shape(yaw), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _rot_y(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*np.shape(a), 3, 3))
    R[..., 0, 0], R[..., 0, 2], R[..., 2, 0], R[..., 2, 2], R[..., 1, 1] = c, s, -s, c, 1.0
    return R


def _smooth(x: np.ndarray, t: np.ndarray, tau: float) -> np.ndarray:
    """Zero-phase first-order smoothing (forward then backward exponential filter)."""
    y = np.array(x, dtype=np.float64, copy=True)
    for idx in (range(1, len(t)), range(len(t) - 2, -1, -1)):
        for i in idx:
            j = i - 1 if idx.step == 1 else i + 1
            a = 1.0 - np.exp(-abs(t[i] - t[j]) / tau)
            y[i] = y[j] + a * (y[i] - y[j])
    return y


def _lag(x: np.ndarray, t: np.ndarray, tau: float) -> np.ndarray:
    """Causal first-order lag of (n, k) samples."""
    if tau <= 0:
        return np.array(x, copy=True)
    y = np.array(x, dtype=np.float64, copy=True)
    for i in range(1, len(t)):
        a = 1.0 - np.exp(-(t[i] - t[i - 1]) / tau)
        y[i] = y[i - 1] + a * (x[i] - y[i - 1])
    return y


def camera_looking_at(pos: np.ndarray, target: np.ndarray, roll: np.ndarray, right: np.ndarray) -> np.ndarray:
    """OpenCV camera rotations (n, 3, 3) at ``pos`` looking at ``target``, then rolled by ``roll`` about the axis.

    Image x is horizontal (``axis x world-up``) while the view is well away from vertical and turns smoothly into
    the body's right (``right``, projected) when looking steeply down (within 25 deg of vertical): a person
    bending over a bin keeps the head upright relative to the body, it never spins about the view axis (a
    world-up construction alone flips its roll there)."""
    z = target - pos
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    x_up = np.cross(z, np.array([0.0, 0.0, 1.0]))
    s_up = np.linalg.norm(x_up, axis=-1, keepdims=True)  # sin of the angle to vertical
    x_body = right - np.sum(right * z, axis=-1, keepdims=True) * z
    x_body /= np.maximum(np.linalg.norm(x_body, axis=-1, keepdims=True), 1e-9)
    w = np.clip((s_up - np.sin(np.deg2rad(10.0))) / (np.sin(np.deg2rad(25.0)) - np.sin(np.deg2rad(10.0))), 0.0, 1.0)
    x = w * x_up / np.maximum(s_up, 1e-9) + (1.0 - w) * x_body
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=-1)
    c, s = np.cos(roll), np.sin(roll)
    Rz = np.zeros((len(roll), 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    return R @ Rz


def human_motion(
    plan: PlanSamples, operator: Operator, cap: CapRig, cfg: MotionConfig, rng: np.random.Generator
) -> HumanMotion:
    """The person's motion on the plan's grid (see the module docstring)."""
    t = plan.t
    n = t.size
    yaw = plan.base[:, 2]
    R_body = _rot_z(yaw)
    fwd = R_body[:, :, 0]
    left = R_body[:, :, 1]
    feet = np.concatenate([plan.base[:, :2], np.zeros((n, 1))], axis=1) + cfg.stand_forward_m * fwd

    # walking: speed of the plan's base -> bob (vertical, step frequency) and sway (sideways, half of it)
    v = np.linalg.norm(np.gradient(plan.base[:, :2], t, axis=0), axis=1) if n > 1 else np.zeros(n)
    gait = np.clip(_smooth(v, t, 0.3) / cfg.walk_speed_mps, 0.0, 1.0)
    phase = 2 * np.pi * cfg.step_hz * np.cumsum(np.concatenate([[0.0], np.diff(t)]) * (gait > 0.05))
    bob = cfg.bob_m * gait * np.sin(phase)
    sway = 0.5 * cfg.bob_m * gait * np.sin(0.5 * phase)
    body_d = bob[:, None] * np.array([0.0, 0.0, 1.0]) + sway[:, None] * left
    # the sync sway before the task (all three phones move with the body)
    if cfg.sync_sway_s > 0:
        a = np.clip(t / cfg.sync_sway_s, 0.0, 1.0)
        env = np.sin(np.pi * a) ** 2
        w = cfg.sync_sway_m * env
        body_d = body_d + w[:, None] * (
            np.sin(2 * np.pi * 1.3 * t)[:, None] * fwd
            + 0.8 * np.sin(2 * np.pi * 0.9 * t + 1.0)[:, None] * left
            + 0.5 * np.sin(2 * np.pi * 1.7 * t)[:, None] * np.array([0.0, 0.0, 1.0])
        )
    hip = feet + operator.hip_z * np.array([0.0, 0.0, 1.0]) + body_d

    # hands: the plan's TCPs, plus tremor, part of the bob, and all of the sync sway
    hand_d = cfg.hand_bob_fraction * (bob[:, None] * np.array([0.0, 0.0, 1.0]) + sway[:, None] * left)
    if cfg.sync_sway_s > 0:
        hand_d = hand_d + (body_d - bob[:, None] * np.array([0.0, 0.0, 1.0]) - sway[:, None] * left)
    T_hands = []
    for T in (plan.T_left, plan.T_right):
        Th = np.array(T, dtype=np.float64, copy=True)
        Th[:, :3, 3] += hand_d + ou_process(rng, t, cfg.hand_tremor_m, 0.3)
        T_hands.append(Th)

    # lean: the smallest forward lean that keeps both TCPs within reach of the shoulders
    L_sh = operator.shoulder_z - operator.hip_z
    grid = np.deg2rad(np.linspace(0.0, cfg.max_lean_deg, 46))
    need = np.full(n, grid[-1])
    done = np.zeros(n, dtype=bool)
    for th in grid:
        ok = np.ones(n, dtype=bool)
        for sgn, Th in ((1.0, T_hands[0]), (-1.0, T_hands[1])):
            local = np.array([np.sin(th) * L_sh, sgn * operator.shoulder_half_width, np.cos(th) * L_sh])
            sh = hip + np.einsum("nij,j->ni", R_body, local)
            ok &= np.linalg.norm(Th[:, :3, 3] - sh, axis=1) <= operator.reach_m
        new = ok & ~done
        need[new] = th
        done |= ok
    lean = _smooth(need, t, cfg.lean_smooth_s)

    # head: neck pivot on the leaning trunk; the cap camera aims at the lagged gaze point
    R_trunk = R_body @ _rot_y(lean)
    neck = hip + np.einsum("nij,j->ni", R_trunk, np.array([0.0, 0.0, operator.neck_z - operator.hip_z]))
    gaze = _lag(plan.look_at, t, cfg.gaze_lag_s)
    jit = ou_process(rng, t, np.deg2rad(cfg.head_jitter_deg), cfg.head_jitter_tau_s)
    T_head_C = cap.T_head_C()
    cam = neck + np.einsum("nij,j->ni", R_trunk, T_head_C[:3, 3])
    for _ in range(3):  # the camera turns with the head: aim, move the camera with the head, re-aim
        R_C = camera_looking_at(cam, gaze, jit[:, 2], -left)
        R_C = rotvec_to_mat(jit * np.array([1.0, 1.0, 0.0])) @ R_C
        R_head = R_C @ T_head_C[:3, :3].T
        cam = neck + np.einsum("nij,j->ni", R_head, T_head_C[:3, 3])
    T_C = np.zeros((n, 4, 4))
    T_C[:, :3, :3] = R_C
    T_C[:, :3, 3] = cam
    T_C[:, 3, 3] = 1.0
    T_cap_I = cv.arkit_camera_to_opencv(T_C)  # the OpenCV <-> ARKit camera flip is its own inverse
    return HumanMotion(t, T_hands[0], T_hands[1], T_cap_I, plan.widths.copy(), hip, lean, list(plan.phase))


def _interp_poses(t: np.ndarray, T: np.ndarray, tf: np.ndarray) -> np.ndarray:
    """Poses (n, 4, 4) at ``t`` -> at ``tf``: linear positions, normalised-linear quaternions (short arc; exact
    enough between samples 10 ms apart)."""
    from common.geometry import mat_to_quat, quat_to_mat

    q = mat_to_quat(T[:, :3, :3])
    flip = np.concatenate([[1.0], np.sign(np.sum(q[1:] * q[:-1], axis=1))])
    q = q * np.cumprod(np.where(flip == 0, 1.0, flip))[:, None]
    qf = np.stack([np.interp(tf, t, q[:, k]) for k in range(4)], axis=1)
    out = np.zeros((tf.size, 4, 4))
    out[:, :3, :3] = quat_to_mat(qf / np.linalg.norm(qf, axis=1, keepdims=True))
    out[:, :3, 3] = np.stack([np.interp(tf, t, T[:, k, 3]) for k in range(3)], axis=1)
    out[:, 3, 3] = 1.0
    return out


def upsample(m: HumanMotion, tf: np.ndarray) -> HumanMotion:
    """The motion on a finer grid ``tf`` (the physics steps)."""
    idx = np.clip(np.searchsorted(m.t, tf, side="right") - 1, 0, m.t.size - 1)
    return HumanMotion(
        tf,
        _interp_poses(m.t, m.T_left, tf),
        _interp_poses(m.t, m.T_right, tf),
        _interp_poses(m.t, m.T_cap_I, tf),
        np.stack([np.interp(tf, m.t, m.widths[:, k]) for k in range(2)], axis=1),
        np.stack([np.interp(tf, m.t, m.hip[:, k]) for k in range(3)], axis=1),
        np.interp(tf, m.t, m.lean_rad),
        [m.phase[i] for i in idx],
    )


__all__ = [
    "OPERATOR_HEIGHTS_M",
    "HumanMotion",
    "MotionConfig",
    "Operator",
    "PlanSamples",
    "camera_looking_at",
    "human_motion",
    "upsample",
]
