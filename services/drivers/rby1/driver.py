"""The RB-Y1 driver's core (no zenoh, no event loop): bring-up, ramp, state mapping, the command path, faults.

Phases: ``down`` -> ``bring_up()`` -> ``ramping`` (to the preset's nominal pose; commands are not accepted) ->
``running`` (RobotCommands pass ``common.robot_interface.CommandGate`` and go out through the SDK command
stream) -> ``fault`` (ordered stop; nothing is forwarded until ``reset()``) ... ``stop()`` -> ``stopped``.

Bring-up order: create_robot, connect, power_on, servo_on, (reset_fault_control_manager if the control manager
is faulted and ``reset_fault_on_start``), enable_control_manager, wait_for_control_ready, time scale and
parameters, grippers (flange power, bus, homing), start_state_update, create_command_stream.

Faults (each one -> ``RobotState.mode = "fault"``, counted ``faults``, logged once with the robot's fault log):
SDK disconnect (``is_connected`` False), control-manager fault (Minor/MajorFault in the state stream), e-stop
(any EMO pressed), the state stream silent for ``state_timeout_s``, the command stream failing or ending, a ramp
that does not converge. The ordered stop cancels the stream and the control; the grippers keep their targets.

Holds (``mode = "hold"``): ramping, the 100 ms command watchdog (joint targets kept, base velocity 0: the
authors' driver watchdog), and ``mode="hold"`` commands.

Threads: ``on_sdk_state`` runs on the SDK's state thread; ``tick`` on the service's tick thread; both meet only
in ``_latest`` under a lock.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from common.errors import HommiError
from common.robot_interface import CheckedCommand, CommandGate, CommandLimits, Measured, SlewLimits
from common.robot_model import COMMAND_JOINTS, NECK_LIMITS, nominal_pose, velocity_limits
from common.schemas import RobotCommand, RobotState
from services.drivers.rby1.commands import StreamTiming, build_command
from services.drivers.rby1.config import Rby1DriverConfig
from services.drivers.rby1.grippers import Grippers
from services.drivers.rby1.kinematics import Kinematics
from services.drivers.rby1.sdk import JointLayout

F64 = NDArray[np.float64]
Phase = Literal["down", "ramping", "running", "fault", "stopped"]
log = logging.getLogger("hommi.rby1")
COUNTERS = (
    "faults",
    "resets",
    "ticks",
    "commands_sent",
    "commands_received",
    "commands_dropped_not_running",
    "hold_ticks",
    "ramp_ticks",
    "states",
    "state_errors",
)


class BringUpError(HommiError):
    """A bring-up step failed; the message names the step."""


@dataclass(frozen=True)
class SdkSample:
    """One SDK state, mapped: joints in COMMAND_JOINTS order, base from odometry, times in ns."""

    robot_ns: int  # the SDK's timestamp (robot PC clock)
    receive_ns: int  # this host's clock at the callback
    q: F64  # (22,) rad
    dq: F64  # (22,) rad/s
    base_xyyaw: F64  # (3,) odometry
    base_velocity: F64  # (3,) base frame (vx, vy, wz), from odometry differences
    emo_pressed: bool
    cm_state: str  # ControlManagerState.State name ("Enabled", "MinorFault", ...) or "" if not given


class OffsetMapper:
    """Robot-PC time -> this host's clock: the smallest observed (receive - robot) offset over a window (the
    sample with the least transport delay), so stamps are monotonic in robot time and never in the future."""

    def __init__(self, window_ns: int) -> None:
        self.window_ns = window_ns
        self._samples: deque[tuple[int, int]] = deque()

    def map(self, robot_ns: int, receive_ns: int) -> int:
        self._samples.append((receive_ns, receive_ns - robot_ns))
        while self._samples and self._samples[0][0] < receive_ns - self.window_ns:
            self._samples.popleft()
        return robot_ns + min(o for _, o in self._samples)


def _ns(ts: Any) -> int:
    """An SDK timestamp (``datetime``, or seconds as float) in ns."""
    if hasattr(ts, "timestamp"):
        return round(ts.timestamp() * 1e9)
    return round(float(ts) * 1e9)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Rby1Driver:
    """See the module docstring. ``now_ns`` is this host's robot clock (monotonic ns)."""

    def __init__(
        self,
        cfg: Rby1DriverConfig,
        rby: ModuleType,
        kinematics: Kinematics,
        now_ns: Callable[[], int],
        *,
        sleep: Callable[[float], None] | None = None,
    ) -> None:
        self.cfg = cfg
        self.rby = rby
        self.kin = kinematics
        self.now_ns = now_ns
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self.phase: Phase = "down"
        self.fault_reason = ""
        self.robot: Any = None
        self.stream: Any = None
        self.layout: JointLayout | None = None
        self.grippers: Grippers | None = None
        self._sleep = sleep
        lo, hi = kinematics.joint_ranges()
        for j, (a, b) in NECK_LIMITS.items():
            i = COMMAND_JOINTS.index(j)
            lo[i], hi[i] = max(lo[i], a), min(hi[i], b)
        self.limits = CommandLimits(q_lo=lo, q_hi=hi, dq_max=velocity_limits())
        self.gate = CommandGate(
            self.limits, SlewLimits.for_robot(cfg.period_s), round(cfg.watchdog_s * 1e9), counters=self.counters
        )
        q = nominal_pose(cfg.preset)
        for j, deg in cfg.nominal_pose_deg.items():
            q[COMMAND_JOINTS.index(j)] = math.radians(deg)
        self.nominal = np.clip(q, lo, hi)
        self.timing = StreamTiming(
            cfg.minimum_time_factor * cfg.period_s, cfg.control_hold_time_s, cfg.base_acceleration
        )
        self._lock = threading.Lock()
        self._latest: SdkSample | None = None
        self._prev_odom: tuple[int, F64] | None = None
        self._base_velocity = np.zeros(3)
        self._clock = OffsetMapper(round(cfg.offset_window_s * 1e9))
        self._pending: RobotCommand | None = None
        self._targets: F64 | None = None  # last joint targets sent (COMMAND_JOINTS)
        self._widths = np.zeros(2)  # last gripper width targets
        self._measured_widths = np.zeros(2)
        self._ramp_q: F64 | None = None
        self._ramp_start_ns = 0
        self._phase_start_ns = 0
        self._hold_cmd = False
        self._ticks = 0
        #: called with every mapped sample on the SDK's thread (the service hands it to its event loop)
        self.listener: Callable[[SdkSample], None] | None = None

    # ------------------------------------------------------------------------------------------ bring-up
    def _step(self, what: str, ok: Any) -> None:
        if ok is False:
            raise BringUpError(f"bring-up failed at {what}")
        log.info("bring-up", extra={"step": what})

    def bring_up(self) -> None:
        """Connect and enable the robot, home the grippers, start the state stream and the command stream."""
        cfg, rby = self.cfg, self.rby
        robot = rby.create_robot(cfg.address, cfg.model)
        self.robot = robot
        self._step(f"connect to {cfg.address}", robot.connect(5, round(cfg.connect_timeout_s * 1000)))
        self.layout = JointLayout.of(robot.model())
        if not robot.is_power_on(cfg.power_pattern):
            self._step(f"power_on({cfg.power_pattern!r})", robot.power_on(cfg.power_pattern))
        if not robot.is_servo_on(cfg.servo_pattern):
            self._step(f"servo_on({cfg.servo_pattern!r})", robot.servo_on(cfg.servo_pattern))
        state = robot.get_control_manager_state().state
        faulted = (rby.ControlManagerState.State.MinorFault, rby.ControlManagerState.State.MajorFault)
        if state in faulted:
            if not cfg.reset_fault_on_start:
                raise BringUpError(
                    f"the control manager is in {state.name}; clear the cause and restart, or set "
                    "reset_fault_on_start: true"
                )
            self._step("reset_fault_control_manager", robot.reset_fault_control_manager())
        self._step("enable_control_manager", robot.enable_control_manager(False))
        state = robot.get_control_manager_state().state
        if state != rby.ControlManagerState.State.Enabled:
            raise BringUpError(f"the control manager is {state.name} after enable_control_manager, not Enabled")
        self._step("wait_for_control_ready", robot.wait_for_control_ready(round(cfg.ready_timeout_s * 1000)))
        robot.set_time_scale(cfg.time_scale)
        if cfg.cutoff_frequency_hz is not None:
            self._step(
                "set_parameter(joint_position_command.cutoff_frequency)",
                robot.set_parameter("joint_position_command.cutoff_frequency", str(cfg.cutoff_frequency_hz)),
            )
        if cfg.grippers.enabled:
            kw = {} if self._sleep is None else {"sleep": self._sleep}
            g = Grippers(rby, robot, cfg.grippers, **kw)  # type: ignore[arg-type]
            g.open()
            g.home()
            self.grippers = g
            self._measured_widths = g.widths()
            self._widths = self._measured_widths.copy()
        robot.start_state_update(self.on_sdk_state, cfg.rate_hz)
        self.stream = robot.create_command_stream(1)
        self.phase = "ramping"
        self._phase_start_ns = self.now_ns()
        log.info("bring-up done: ramping to the nominal pose", extra={"preset": cfg.preset})

    # ------------------------------------------------------------------------------------------ state
    def on_sdk_state(self, state: Any, cm_state: Any = None) -> SdkSample | None:
        """SDK state callback: map and keep the sample (returns it, for the service to publish)."""
        assert self.layout is not None
        try:
            rx = self.now_ns()
            t = _ns(state.timestamp)
            T = np.asarray(state.odometry, dtype=np.float64)
            base = np.array([T[0, 2], T[1, 2], math.atan2(T[1, 0], T[0, 0])])
            emo = any(int(e.state) == int(self.rby.EMOState.State.Pressed) for e in state.emo_states)
            sample = SdkSample(
                robot_ns=t,
                receive_ns=rx,
                q=self.layout.ours(state.position),
                dq=self.layout.ours(state.velocity),
                base_xyyaw=base,
                base_velocity=self._odometry_velocity(t, base),
                emo_pressed=emo,
                cm_state="" if cm_state is None else str(cm_state.state.name),
            )
        except Exception as e:  # a malformed state must not kill the SDK's thread
            self.counters["state_errors"] += 1
            if self.counters["state_errors"] <= 5:
                log.warning("unusable SDK state", extra={"error": f"{type(e).__name__}: {e}"})
            return None
        with self._lock:
            self._latest = sample
        self.counters["states"] += 1
        if self.listener is not None:
            self.listener(sample)
        return sample

    def _odometry_velocity(self, t_ns: int, base: F64) -> F64:
        prev = self._prev_odom
        self._prev_odom = (t_ns, base)
        if prev is None or t_ns <= prev[0]:
            return self._base_velocity.copy()
        dt = (t_ns - prev[0]) / 1e9
        dx, dy = base[0] - prev[1][0], base[1] - prev[1][1]
        c, s = math.cos(base[2]), math.sin(base[2])
        v = np.array([c * dx + s * dy, -s * dx + c * dy, _wrap(float(base[2] - prev[1][2]))]) / dt
        a = min(1.0, dt / 0.02)  # first-order low-pass, 20 ms
        self._base_velocity = (1.0 - a) * self._base_velocity + a * v
        return self._base_velocity.copy()

    @property
    def latest(self) -> SdkSample | None:
        with self._lock:
            return self._latest

    @property
    def mode(self) -> Literal["ok", "hold", "fault"]:
        if self.phase in ("fault", "stopped", "down"):
            return "fault"
        if self.phase == "ramping" or self.gate.holding or self._hold_cmd:
            return "hold"
        return "ok"

    def state_message(self, sample: SdkSample, seq: int) -> RobotState:
        """The RobotState for ``sample`` (capture time on this host's clock)."""
        if self.cfg.state_timestamp == "robot":
            capture = self._clock.map(sample.robot_ns, sample.receive_ns)
        else:
            capture = sample.receive_ns - round(self.cfg.state_latency_ms * 1e6)
        left, right, head = self.kin.poses(sample.base_xyyaw, sample.q)
        x, y, yaw = (float(v) for v in sample.base_xyyaw)
        return RobotState(
            seq=seq,
            capture_ns=max(0, capture),
            joint_names=COMMAND_JOINTS,
            q=sample.q,
            dq=sample.dq,
            base_pose=np.array([x, y, 0.0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]),
            base_velocity=sample.base_velocity,
            ee_left=left,
            ee_right=right,
            head_pose=head,
            gripper_widths=self._measured_widths.copy(),
            mode=self.mode,
        )

    # ------------------------------------------------------------------------------------------ commands
    def on_command(self, cmd: RobotCommand) -> None:
        """A RobotCommand from the wire (the newest one per tick is used)."""
        self.counters["commands_received"] += 1
        if self.phase != "running":
            self.counters["commands_dropped_not_running"] += 1
            return
        self._pending = cmd

    def tick(self) -> None:
        """One control period: fault checks, then ramp / command / hold, one command on the stream."""
        now = self.now_ns()
        self._ticks += 1
        self.counters["ticks"] += 1
        if self.phase not in ("ramping", "running"):
            return
        sample = self.latest
        reason = self._fault_check(sample, now)
        if reason:
            self.fault(reason)
            return
        if sample is None:  # ramping, no state yet (bounded by ready_timeout_s in _fault_check)
            return
        if self.phase == "ramping":
            self._ramp(sample, now)
            return
        self._run(sample, now)

    def _fault_check(self, sample: SdkSample | None, now: int) -> str:
        cfg = self.cfg
        if sample is None:
            if now - self._phase_start_ns > cfg.ready_timeout_s * 1e9:
                return f"no robot state within {cfg.ready_timeout_s} s of bring-up"
            return ""
        if now - sample.receive_ns > cfg.state_timeout_s * 1e9:
            return f"state stream timeout: no SDK state for {(now - sample.receive_ns) / 1e6:.0f} ms"
        if sample.emo_pressed:
            return "e-stop pressed"
        if sample.cm_state in ("MinorFault", "MajorFault"):
            return f"control manager fault: {sample.cm_state}"
        if self._ticks % cfg.connection_check_every == 0 and not self.robot.is_connected():
            return "SDK disconnected"
        if self.stream is not None and self.stream.is_done():
            return "command stream ended"
        return ""

    def _ramp(self, sample: SdkSample, now: int) -> None:
        cfg = self.cfg
        if self._ramp_q is None:
            self._ramp_q = np.clip(sample.q, self.limits.q_lo, self.limits.q_hi)
            self._ramp_start_ns = now
        step = math.radians(cfg.ramp.max_step_deg)
        self._ramp_q = self._ramp_q + np.clip(self.nominal - self._ramp_q, -step, step)
        self.counters["ramp_ticks"] += 1
        if not self._send(self._ramp_q, np.zeros(3), self._widths):
            return
        done = np.all(self._ramp_q == self.nominal) and np.all(
            np.abs(sample.q - self.nominal) <= math.radians(cfg.ramp.tolerance_deg)
        )
        if done:
            self._enter_running(now, self.nominal)
            log.info("nominal pose reached: accepting commands", extra={"s": (now - self._ramp_start_ns) / 1e9})
        elif now - self._ramp_start_ns > cfg.ramp.timeout_s * 1e9:
            worst = COMMAND_JOINTS[int(np.argmax(np.abs(sample.q - self.nominal)))]
            self.fault(f"ramp to the nominal pose did not converge within {cfg.ramp.timeout_s} s (worst: {worst})")

    def _enter_running(self, now: int, targets: F64) -> None:
        self.phase = "running"
        self._targets = targets.copy()
        self.gate.reset(now)
        self._pending = None
        self._hold_cmd = False

    def _run(self, sample: SdkSample, now: int) -> None:
        cmd, self._pending = self._pending, None
        if cmd is not None:
            c = self.gate.accept(cmd, Measured(sample.q, sample.base_velocity), now)
            if c is not None:
                self._apply(c)
        if self.gate.poll(now):
            log.warning("command watchdog: holding", extra={"timeout_s": self.cfg.watchdog_s})
        assert self._targets is not None
        if self.gate.holding:
            self.counters["hold_ticks"] += 1
            self._send(self._targets, np.zeros(3), self._widths)
            return
        last = self.gate.last
        base = np.zeros(3) if last is None else last.base_velocity
        self._send(self._targets, base, self._widths)

    def _apply(self, c: CheckedCommand) -> None:
        self._targets = c.q.copy()
        self._widths = c.gripper_widths.copy()
        self._hold_cmd = c.hold

    def _send(self, q: F64, base_velocity: F64, widths: F64) -> bool:
        assert self.layout is not None
        try:
            builder = build_command(self.rby, self.layout, q, base_velocity, self.timing)
            fb = self.stream.send_command(builder, self.cfg.stream_timeout_ms)
        except Exception as e:  # the SDK raises RuntimeError on a failed stream write or timeout
            self.fault(f"command stream failed: {type(e).__name__}: {e}")
            return False
        status = getattr(fb, "status", None)
        finished = self.rby.RobotCommandFeedback.Status.Finished
        if status is not None and int(status) == int(finished):
            self.fault(f"command stream finished: {fb.finish_code.name}")
            return False
        self.counters["commands_sent"] += 1
        if self.grippers is not None:
            self.grippers.command(widths)
            self._measured_widths = self.grippers.widths()
        return True

    # ------------------------------------------------------------------------------------------ faults
    def fault(self, reason: str) -> None:
        """Enter ``fault``: ordered stop of the motion, one clear log line, nothing forwarded until ``reset``."""
        if self.phase == "fault":
            return
        self.phase = "fault"
        self.fault_reason = reason
        self.counters["faults"] += 1
        for what in ("stream.cancel", "cancel_control"):
            try:
                (self.stream.cancel if what == "stream.cancel" else self.robot.cancel_control)()
            except Exception as e:
                log.warning("ordered stop step failed", extra={"step": what, "error": str(e)})
        fault_log: list[str] = []
        try:
            fault_log = list(self.robot.get_fault_log_list())[-5:]
        except Exception as e:
            fault_log = [f"(fault log unavailable: {e})"]
        log.error(
            "RB-Y1 FAULT: motion stopped, commands are not forwarded until an explicit reset",
            extra={"reason": reason, "robot_fault_log": fault_log},
        )

    def reset(self) -> str:
        """Explicit reset after a fault: clear the control manager, re-enable, new stream; the robot then holds
        its measured pose until commands arrive. Raises ``BringUpError`` if the cause persists."""
        if self.phase != "fault":
            raise BringUpError(f"reset: the driver is {self.phase}, not in fault")
        sample = self.latest
        if sample is not None and sample.emo_pressed:
            raise BringUpError("reset: the e-stop is still pressed")
        robot = self.robot
        if not robot.is_connected():
            self._step("reconnect", robot.connect(5, round(self.cfg.connect_timeout_s * 1000)))
        self._step("reset_fault_control_manager", robot.reset_fault_control_manager())
        self._step("enable_control_manager", robot.enable_control_manager(False))
        self._step("wait_for_control_ready", robot.wait_for_control_ready(round(self.cfg.ready_timeout_s * 1000)))
        self.stream = robot.create_command_stream(1)
        now = self.now_ns()
        sample = self.latest
        if sample is None or now - sample.receive_ns > self.cfg.state_timeout_s * 1e9:
            raise BringUpError("reset: no fresh robot state")
        q = np.clip(sample.q, self.limits.q_lo, self.limits.q_hi)
        self._enter_running(now, q)
        self.counters["resets"] += 1
        was, self.fault_reason = self.fault_reason, ""
        log.warning("fault reset: holding the measured pose", extra={"cleared": was})
        return f"reset after: {was}"

    def stop(self) -> None:
        """Ordered stop at shutdown: stream, control, control manager, state stream, grippers, power, link."""
        robot = self.robot
        if robot is None:
            self.phase = "stopped"
            return
        steps: list[tuple[str, Callable[[], Any]]] = [
            ("stream.cancel", lambda: self.stream.cancel() if self.stream is not None else None),
            ("cancel_control", robot.cancel_control),
            ("disable_control_manager", robot.disable_control_manager),
            ("stop_state_update", robot.stop_state_update),
            ("grippers.release", lambda: self.grippers.release() if self.grippers is not None else None),
        ]
        if self.cfg.grippers.enabled:
            steps += [
                (f"flange {s} 0 V", lambda s=s: robot.set_tool_flange_output_voltage(s, 0)) for s in ("left", "right")
            ]
        if self.cfg.power_off_on_stop:
            steps.append(("power_off", lambda: robot.power_off(self.cfg.power_pattern)))
        steps.append(("disconnect", robot.disconnect))
        for what, fn in steps:
            try:
                fn()
            except Exception as e:
                log.warning("stop step failed", extra={"step": what, "error": str(e)})
        self.phase = "stopped"
        log.info("RB-Y1 stopped")
