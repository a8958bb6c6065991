"""The RB-Y1's two Dynamixel grippers (rby1-sdk ``DynamixelBus``): homing, width calibration, width control.

Homing (as the HoMMI authors' ``gripper/gripper.py``): in current mode drive ``homing_current_a`` one way, then
the other, until the encoder stops changing for ``homing_stall_samples`` readings; the extremes are the
gripper's encoder range. A range smaller than ``min_range_rad`` (a stuck or unpowered gripper) is an error.
Widths map onto that range through the configured calibration (piecewise linear, encoder fraction -> metres);
commands go out in current-based position mode with ``grip_current_a`` as the current limit, so a grasp presses
with a bounded force instead of stalling the motor.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from common.errors import HommiError
from common.robot_model import GRIPPER_WIDTH_MAX
from services.drivers.rby1.config import GripperConfig

F64 = NDArray[np.float64]
log = logging.getLogger("hommi.rby1.grippers")


class GripperError(HommiError):
    """The gripper bus or a gripper failed (not found, homing failed, read error)."""


class Calibration:
    """Encoder position (rad) <-> opening width (m) for one gripper, from its homing range."""

    def __init__(self, q_min: float, q_max: float, points: list[tuple[float, float]]) -> None:
        self.q_min = float(q_min)
        self.q_max = float(q_max)
        self.frac = np.array([p[0] for p in points], dtype=np.float64)
        self.width = np.array([p[1] for p in points], dtype=np.float64)
        self._w_sorted = self.width[0] > self.width[-1]  # widths decreasing with the encoder (usual)

    def width_of(self, q: float) -> float:
        f = (q - self.q_min) / (self.q_max - self.q_min)
        return float(np.interp(f, self.frac, self.width))

    def q_of(self, width: float) -> float:
        w = min(max(float(width), float(self.width.min())), float(self.width.max()))
        if self._w_sorted:
            f = float(np.interp(w, self.width[::-1], self.frac[::-1]))
        else:
            f = float(np.interp(w, self.width, self.frac))
        return self.q_min + f * (self.q_max - self.q_min)


class Grippers:
    """Both grippers on one bus; ``home()`` once, then ``command(widths)`` / ``widths()`` every tick."""

    def __init__(
        self,
        rby: ModuleType,
        robot: Any,
        cfg: GripperConfig,
        *,
        sleep: Callable[[float], None] = time.sleep,
        now: Callable[[], float] = time.monotonic,
    ) -> None:
        self.rby = rby
        self.robot = robot
        self.cfg = cfg
        self.ids = list(cfg.ids)  # [left, right]
        self._sleep = sleep
        self._now = now
        self.bus: Any = None
        self.calibration: list[Calibration] = []
        self._last_widths = np.zeros(2)

    def open(self) -> None:
        for side in ("left", "right"):
            if not self.robot.set_tool_flange_output_voltage(side, self.cfg.flange_voltage):
                raise GripperError(f"could not power the {side} tool flange at {self.cfg.flange_voltage} V")
        bus = self.rby.DynamixelBus(self.cfg.device)
        if not bus.open_port():
            raise GripperError(f"cannot open the gripper bus {self.cfg.device!r}")
        if not bus.set_baud_rate(self.cfg.baudrate):
            raise GripperError(f"cannot set the gripper bus to {self.cfg.baudrate} bit/s")
        bus.set_torque_constant([1.0, 1.0])
        dead = [i for i in self.ids if not bus.ping(i)]
        if dead:
            raise GripperError(f"Dynamixel ids {dead} do not answer on {self.cfg.device!r}")
        self.bus = bus

    def _mode(self, mode: int) -> None:
        self.bus.group_sync_write_torque_enable([(i, 0) for i in self.ids])
        self.bus.group_sync_write_operating_mode([(i, mode) for i in self.ids])
        self.bus.group_sync_write_torque_enable([(i, 1) for i in self.ids])

    def _read(self) -> dict[int, float]:
        rv = self.bus.group_fast_sync_read_encoder(self.ids)
        if rv is None:
            raise GripperError("gripper encoder read failed")
        return {int(i): float(q) for i, q in rv}

    def home(self) -> None:
        """Find both grippers' encoder ranges, then switch to current-based position control."""
        self._mode(self.rby.DynamixelBus.CurrentControlMode)
        lo = dict.fromkeys(self.ids, np.inf)
        hi = dict.fromkeys(self.ids, -np.inf)
        deadline = self._now() + self.cfg.homing_timeout_s
        try:
            for direction in (1.0, -1.0):
                current = direction * self.cfg.homing_current_a
                self.bus.group_sync_write_send_torque([(i, current) for i in self.ids])
                prev: dict[int, float] | None = None
                still = 0
                while still < self.cfg.homing_stall_samples:
                    if self._now() > deadline:
                        raise GripperError(f"gripper homing found no end stop within {self.cfg.homing_timeout_s} s")
                    q = self._read()
                    for i in self.ids:
                        lo[i], hi[i] = min(lo[i], q[i]), max(hi[i], q[i])
                    still = still + 1 if prev == q else 0
                    prev = q
                    self._sleep(self.cfg.homing_period_s)
        finally:
            self.bus.group_sync_write_send_torque([(i, 0.0) for i in self.ids])
        small = {i: hi[i] - lo[i] for i in self.ids if hi[i] - lo[i] < self.cfg.min_range_rad}
        if small:
            raise GripperError(f"gripper homing range too small (stuck or unpowered?): {small} rad")
        self.calibration = [Calibration(lo[i], hi[i], self.cfg.calibration) for i in self.ids]
        log.info("grippers homed", extra={"ranges": {i: (lo[i], hi[i]) for i in self.ids}})
        self._mode(self.rby.DynamixelBus.CurrentBasedPositionControlMode)
        self.bus.group_sync_write_send_torque([(i, self.cfg.grip_current_a) for i in self.ids])

    def command(self, widths: F64) -> None:
        """Drive (left, right) to ``widths`` (m, clipped to the calibrated range)."""
        w = np.clip(np.asarray(widths, dtype=np.float64), 0.0, GRIPPER_WIDTH_MAX)
        self.bus.group_sync_write_send_position(
            [(i, c.q_of(float(x))) for i, c, x in zip(self.ids, self.calibration, w, strict=True)]
        )

    def widths(self) -> F64:
        """Measured (left, right) widths (m); the last good reading if one read fails (logged)."""
        try:
            q = self._read()
        except GripperError as e:
            log.warning("gripper read failed", extra={"error": str(e)})
            return self._last_widths.copy()
        self._last_widths = np.array([c.width_of(q[i]) for i, c in zip(self.ids, self.calibration, strict=True)])
        return self._last_widths.copy()

    def release(self) -> None:
        """Torque off (ordered stop)."""
        if self.bus is not None:
            self.bus.group_sync_write_torque_enable([(i, 0) for i in self.ids])
