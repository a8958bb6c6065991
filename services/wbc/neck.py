"""Look-at controller of the 2-DoF neck, outside the IK (paper "3D Look-at Point Action Representation").

The target head rotation is built from the *current* head position ``c`` and orientation with the paper's
construction (``common.geometry.look_at_rotation``), in the head camera convention (x right, y down,
z forward, as ``common.schemas``): ``R_t = [x_hat, y_hat, d_hat]`` with ``d_hat`` the unit vector from ``c``
to the look-at point.

The neck is pan-tilt (``services.wbc.ik_model.NeckGeometry``): in the neck-pan body frame ``N`` (the head at
zero neck angles) the tilt link's forward axis (its x axis, the camera's z) is
``Rz(head_0) Ry(head_1) e_x = (cos h0 cos h1, sin h0 cos h1, -sin h1)``, so with ``f = R_wN^T R_t e_z``:
``head_0 = atan2(f_y, f_x)`` and ``head_1 = atan2(-f_z, hypot(f_x, f_y))`` (positive pitch looks down).
The roll the construction leaves in ``R_t`` is not reachable by a pan-tilt neck and is dropped.
The result is clamped to the neck's position limits, then rate-limited from the last command.

The gaze is aimed from the head camera's optical centre (``common.robot_model.HEAD_CAMERA_POS`` in the tilt
link, pitched down by ``HEAD_CAMERA_PITCH_DEG``), not from the neck pivot: in training the look-at point is
where the camera's centre ray meets the scene, and aiming from the pivot is off by about atan(0.05 / d) (2.9 deg
at 1 m, 5.7 deg at 0.5 m). The camera centre moves with the neck angles, so the angles are found by a short
fixed-point iteration (angles -> camera centre -> angles; the offset is small against the gaze distance, so it
contracts: a few rounds reach 1e-9 rad at 0.5 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from common.geometry import look_at_rotation

F64 = NDArray[np.float64]

#: Head camera axes in the neck-tilt link frame (columns: camera x = -y_link, y = -z_link, z = x_link).
R_LINK_CAMERA: F64 = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
R_LINK_CAMERA.setflags(write=False)


def rot_z(a: float) -> F64:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(a: float) -> F64:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def head_rotation(R_world_pan: F64, neck_q: F64) -> F64:
    """World orientation of the head camera frame at neck angles ``(head_0, head_1)``."""
    return R_world_pan @ rot_z(float(neck_q[0])) @ rot_y(float(neck_q[1])) @ R_LINK_CAMERA


def neck_angles_for(R_world_pan: F64, R_target_camera: F64, fallback_yaw: float = 0.0) -> F64:
    """(head_0, head_1) whose forward axis is the target camera frame's z axis (roll dropped)."""
    f = R_world_pan.T @ R_target_camera[:, 2]
    horiz = float(np.hypot(f[0], f[1]))
    yaw = float(np.arctan2(f[1], f[0])) if horiz > 1e-9 else fallback_yaw
    pitch = float(np.arctan2(-f[2], horiz))
    return np.array([yaw, pitch])


@dataclass(frozen=True)
class NeckLimits:
    lower: F64  # (2,) rad
    upper: F64  # (2,) rad
    max_velocity: F64  # (2,) rad/s, already scaled


#: Fixed-point rounds of the camera-centre correction (at most; stops when the angles change < 1e-9 rad).
CAMERA_ROUNDS = 12


class NeckController:
    """Look-at point -> neck position command (position and velocity limited), aimed from the camera centre
    ``camera_pos`` (m, neck-tilt link frame) whose optical axis is pitched ``camera_pitch`` (rad) below the link's
    x axis; ``camera_pos = 0, camera_pitch = 0`` aims from the pivot."""

    def __init__(
        self,
        limits: NeckLimits,
        dt: float,
        camera_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
        camera_pitch: float = 0.0,
    ) -> None:
        self.limits = limits
        self.dt = dt
        self.camera_pos = np.asarray(camera_pos, dtype=np.float64)
        self.camera_pitch = float(camera_pitch)
        self.degenerate = 0  # look-at points at the head: inside the camera centre's sphere around the pivot
        #: Look-at points this close to the pivot (m) are degenerate: the camera centre's distance from it.
        self._inner_radius = float(np.linalg.norm(self.camera_pos)) + 1e-6
        # Per-tick scalars, computed once (limits and camera are fixed for the controller's life).
        self._camera = (float(self.camera_pos[0]), float(self.camera_pos[1]), float(self.camera_pos[2]))
        self._at_pivot = not self.camera_pos.any() and self.camera_pitch == 0.0
        self._bounds = tuple(
            (float(limits.lower[i]), float(limits.upper[i]), float(limits.max_velocity[i]) * dt) for i in range(2)
        )

    def camera_centre(self, pivot: F64, R_world_pan: F64, neck_q: F64) -> F64:
        """The camera's optical centre in the world at neck angles ``neck_q``."""
        return pivot + R_world_pan @ rot_z(float(neck_q[0])) @ rot_y(float(neck_q[1])) @ self.camera_pos

    def desired(self, head_pos: F64, R_world_pan: F64, neck_q: F64, look_at: F64) -> F64:
        """Unclamped neck angles that point the camera's optical axis at ``look_at`` from its centre (``head_pos``
        is the neck pivot); the current angles if the point is degenerate."""
        if self._at_pivot:
            R_cur = head_rotation(R_world_pan, neck_q)
            try:
                R_t = look_at_rotation(head_pos, look_at, R_cur)
            except ValueError:
                self.degenerate += 1
                return np.array(neck_q, dtype=np.float64)
            return neck_angles_for(R_world_pan, R_t, fallback_yaw=float(neck_q[0]))
        # In the pan frame (origin at the pivot): camera centre c(h) = Rz(h0) Ry(h1) p; the view direction
        # f = l - c(h) gives h0 = atan2(f_y, f_x), h1 = atan2(-f_z, |f_xy|) - pitch (what neck_angles_for does
        # with R_t's z axis; the roll never matters). Scalar math: this runs every tick.
        lx, ly, lz = (R_world_pan.T @ (np.asarray(look_at, dtype=np.float64) - head_pos)).tolist()
        px, py, pz = self._camera
        if math.sqrt(lx * lx + ly * ly + lz * lz) <= self._inner_radius:
            # Not outside the sphere the camera centre moves on: a camera that looks away from the pivot (as
            # mounted) cannot aim its optical axis at it (the iteration would flip between opposite directions,
            # e.g. for a point at the pivot).
            self.degenerate += 1
            return np.array(neck_q, dtype=np.float64)
        h0, h1 = float(neck_q[0]), float(neck_q[1])
        for _ in range(CAMERA_ROUNDS):
            c1, s1 = math.cos(h1), math.sin(h1)
            x, z = c1 * px + s1 * pz, -s1 * px + c1 * pz
            c0, s0 = math.cos(h0), math.sin(h0)
            fx, fy, fz = lx - (c0 * x - s0 * py), ly - (s0 * x + c0 * py), lz - z
            horiz = math.hypot(fx, fy)
            if horiz + abs(fz) < 1e-6:
                self.degenerate += 1
                return np.array(neck_q, dtype=np.float64)
            n0 = math.atan2(fy, fx) if horiz > 1e-9 else h0
            n1 = math.atan2(-fz, horiz) - self.camera_pitch
            done = abs(n0 - h0) < 1e-9 and abs(n1 - h1) < 1e-9
            h0, h1 = n0, n1
            if done:
                break
        return np.array([h0, h1])

    def step(self, head_pos: F64, R_world_pan: F64, neck_q: F64, look_at: F64, last_cmd: F64) -> tuple[F64, F64]:
        """(position command, velocity) for this tick, moving from ``last_cmd`` (which is within limits)."""
        want = self.desired(head_pos, R_world_pan, neck_q, look_at)
        q = np.empty(2)
        for i, (lo, hi, dmax) in enumerate(self._bounds):
            w = min(max(float(want[i]), lo), hi)
            last = float(last_cmd[i])
            q[i] = min(max(last + min(max(w - last, -dmax), dmax), lo), hi)
        return q, (q - last_cmd) / self.dt
