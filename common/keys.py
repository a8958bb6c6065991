"""Every Zenoh key expression of the project, versioned, with the QoS of each stream.

Layout (``<robot>`` is the robot id, ``<cam>`` a camera id, ``<svc>`` a service name)::

    hommi/@v1/<robot>/sensors/camera/<cam>/{rgb,depth,pointmap}   CameraFrame     sim | drivers -> bridge
    hommi/@v1/<robot>/state/robot                                 RobotState      sim|drivers -> wbc, bridge, >=100 Hz
    hommi/@v1/<robot>/robot/command                               RobotCommand    wbc -> sim | drivers (100 Hz)
    hommi/@v1/<robot>/bridge/target                               WbcTarget       bridge -> wbc (10 Hz)
    hommi/@v1/<robot>/policy/obs/<client>                         ObservationWindow  bridge -> policy_server
    hommi/@v1/<robot>/policy/actions/<client>                     ActionChunk     policy_server -> bridge
    hommi/@v1/<robot>/policy/meta                                 PolicyMeta      queryable of the policy server
    hommi/@v1/<robot>/clock                                       Clock           sim (lockstep) -> everyone
    hommi/@v1/<robot>/clock/ack/<svc>                             ClockAck        lockstep participants -> sim
    hommi/@v1/<robot>/sim/scene                                   SceneStatus     sim (2 Hz)
    hommi/@v1/<robot>/sim/objects                                 SceneObjects    sim -> bridge (privileged), eval
    hommi/@v1/<robot>/sim/reset                                   SimReset        eval -> sim
    hommi/@v1/<robot>/live/<svc>                                  liveliness token of each service
    hommi/@v1/<robot>/health/<svc>                                Health          queryable of each service
    hommi/@v1/<robot>/reset/<svc>                                 Health          queryable: explicit fault reset

The ``@v1`` chunk is verbatim in Zenoh, so wildcards never cross protocol versions.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum
from typing import Literal

from common.errors import ConfigError

ROOT = "hommi/@v1"
_ID = re.compile(r"^[a-z0-9_]+$")
CameraKind = Literal["rgb", "depth", "pointmap"]


class Stream(Enum):
    CAMERA = "camera"
    STATE = "state"
    COMMAND = "command"
    TARGET = "target"
    POLICY_OBS = "policy_obs"
    POLICY_ACTIONS = "policy_actions"
    CLOCK = "clock"
    CLOCK_ACK = "clock_ack"
    STATUS = "status"
    SIM_OBJECTS = "sim_objects"
    SIM_RESET = "sim_reset"


@dataclass(frozen=True)
class QoS:
    """Publisher QoS and the receiver policy of a stream.

    ``receiver="latest"`` keeps only the newest sample (older unread ones count as dropped);
    ``receiver="fifo"`` queues up to ``depth`` samples and counts overflow as dropped.
    """

    congestion: Literal["drop", "block"]
    priority: Literal["real_time", "interactive_high", "interactive_low", "data_high", "data", "data_low"]
    express: bool
    receiver: Literal["latest", "fifo"]
    depth: int = 1


QOS: dict[Stream, QoS] = {
    Stream.CAMERA: QoS("drop", "data", False, "latest"),
    Stream.STATE: QoS("drop", "data_high", False, "latest"),
    Stream.COMMAND: QoS("block", "real_time", True, "fifo", 64),
    Stream.TARGET: QoS("block", "real_time", True, "fifo", 64),
    Stream.POLICY_OBS: QoS("block", "interactive_high", False, "latest"),
    Stream.POLICY_ACTIONS: QoS("block", "real_time", True, "fifo", 16),
    Stream.CLOCK: QoS("block", "real_time", True, "fifo", 1024),
    Stream.CLOCK_ACK: QoS("block", "real_time", True, "fifo", 1024),
    Stream.STATUS: QoS("block", "data_low", False, "latest"),
    Stream.SIM_OBJECTS: QoS("drop", "data_high", False, "latest"),
    Stream.SIM_RESET: QoS("block", "real_time", True, "fifo", 16),
}

LOCKSTEP_QOS: dict[Stream, QoS] = {
    **QOS,
    # In lockstep nothing may be dropped: determinism needs every sample the sim published.
    Stream.CAMERA: QoS("block", "data", False, "latest"),
    Stream.STATE: QoS("block", "data_high", False, "latest"),
    Stream.SIM_OBJECTS: QoS("block", "data_high", False, "latest"),
}


def check_id(value: str, what: str) -> str:
    if not _ID.match(value):
        raise ConfigError(f"{what} {value!r} must match [a-z0-9_]+ (it becomes one key chunk)")
    return value


class Keys:
    """Key expressions of one robot."""

    def __init__(self, robot_id: str) -> None:
        self.robot_id = check_id(robot_id, "robot id")
        self.prefix = f"{ROOT}/{robot_id}"

    def camera(self, cam: str, kind: CameraKind) -> str:
        check_id(cam, "camera id")
        if kind not in ("rgb", "depth", "pointmap"):
            raise ConfigError(f"camera stream kind {kind!r} is not one of 'rgb', 'depth', 'pointmap'")
        return f"{self.prefix}/sensors/camera/{cam}/{kind}"

    @property
    def cameras(self) -> str:
        return f"{self.prefix}/sensors/camera/**"

    @property
    def robot_state(self) -> str:
        return f"{self.prefix}/state/robot"

    @property
    def robot_command(self) -> str:
        return f"{self.prefix}/robot/command"

    @property
    def wbc_target(self) -> str:
        return f"{self.prefix}/bridge/target"

    def policy_obs(self, client: str) -> str:
        return f"{self.prefix}/policy/obs/{check_id(client, 'client id')}"

    @property
    def policy_obs_any(self) -> str:
        return f"{self.prefix}/policy/obs/*"

    def policy_actions(self, client: str) -> str:
        return f"{self.prefix}/policy/actions/{check_id(client, 'client id')}"

    @property
    def policy_meta(self) -> str:
        return f"{self.prefix}/policy/meta"

    @property
    def clock(self) -> str:
        return f"{self.prefix}/clock"

    def clock_ack(self, service: str) -> str:
        return f"{self.prefix}/clock/ack/{check_id(service, 'service name')}"

    @property
    def clock_ack_any(self) -> str:
        return f"{self.prefix}/clock/ack/*"

    @property
    def scene_status(self) -> str:
        return f"{self.prefix}/sim/scene"

    @property
    def sim_objects(self) -> str:
        return f"{self.prefix}/sim/objects"

    @property
    def sim_reset(self) -> str:
        return f"{self.prefix}/sim/reset"

    def live(self, service: str) -> str:
        return f"{self.prefix}/live/{check_id(service, 'service name')}"

    @property
    def live_any(self) -> str:
        return f"{self.prefix}/live/*"

    def health(self, service: str) -> str:
        return f"{self.prefix}/health/{check_id(service, 'service name')}"

    def reset(self, service: str) -> str:
        """Queryable of a service that needs an explicit reset after a fault (the RB-Y1 driver)."""
        return f"{self.prefix}/reset/{check_id(service, 'service name')}"

    @property
    def all(self) -> str:
        return f"{self.prefix}/**"
