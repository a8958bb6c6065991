"""Camera poses at capture time: ``T_base_camera = T_base_link(t) @ T_link_camera``.

The link's pose comes from the robot's own state stream (``RobotState``, odometry frame): the head link is
``head_pose`` (the head site sits at the neck-tilt link origin, ``common.robot_model.add_frame_sites``), an arm's
last link is its TCP moved back by the model's TCP offset, the base is ``base_pose``. States are interpolated to
the frame's capture time (lerp + slerp); a frame newer than the newest state by more than ``extrapolate_ns``, or
older than the history, gets no pose (and is not published: a frame with a guessed pose would lie).
"""

from __future__ import annotations

import bisect
from collections import deque

import numpy as np

from common.errors import ConfigError, options
from common.geometry import T_inv, T_to_pose7, make_T, pose7_interp, pose7_to_T
from common.robot_model import SDK_NAMES, NameMap
from common.schemas import RobotState


def link_pose_odom(state: RobotState, link: str, names: NameMap = SDK_NAMES) -> np.ndarray:
    """4x4 pose of ``link`` in odometry from a robot state."""
    if link == names.head_body:
        return pose7_to_T(state.head_pose)
    if link in (names.left_ee_body, names.right_ee_body):
        tcp = state.ee_left if link == names.left_ee_body else state.ee_right
        return pose7_to_T(tcp) @ make_T(np.eye(3), -np.asarray(names.tcp_offset))
    if link == names.base_body:
        return pose7_to_T(state.base_pose)
    valid = [names.head_body, names.left_ee_body, names.right_ee_body, names.base_body]
    raise ConfigError(f"camera link {link!r} is not tracked by RobotState; supported: {options(valid)}")


class LinkPoseHistory:
    """Recent ``T_base_link`` (as 7-vectors) of a set of links, by state capture time."""

    def __init__(self, links: list[str], horizon_ns: int = 2_000_000_000, extrapolate_ns: int = 20_000_000) -> None:
        for link in links:  # validate now, not at the first state
            link_pose_odom(_probe_state(), link)
        self.links = list(dict.fromkeys(links))
        self.horizon_ns = horizon_ns
        self.extrapolate_ns = extrapolate_ns
        self._t: deque[int] = deque()
        self._p: deque[dict[str, np.ndarray]] = deque()
        self.out_of_order = 0

    def add(self, st: RobotState) -> None:
        if self._t and st.capture_ns <= self._t[-1]:
            self.out_of_order += 1
            return
        T_ob = pose7_to_T(st.base_pose)
        Tinv = T_inv(T_ob)

        self._t.append(st.capture_ns)
        self._p.append({link: T_to_pose7(Tinv @ link_pose_odom(st, link)) for link in self.links})
        while self._t and self._t[0] < st.capture_ns - self.horizon_ns:
            self._t.popleft()
            self._p.popleft()

    @property
    def newest_ns(self) -> int | None:
        return self._t[-1] if self._t else None

    def at(self, link: str, t_ns: int) -> np.ndarray | None:
        """4x4 ``T_base_link`` at ``t_ns``, or None if the states do not cover it."""
        if not self._t:
            return None
        ts = self._t
        if t_ns >= ts[-1]:
            return pose7_to_T(self._p[-1][link]) if t_ns - ts[-1] <= self.extrapolate_ns else None
        if t_ns < ts[0]:
            return None
        i = bisect.bisect_right(ts, t_ns)
        t0, t1 = ts[i - 1], ts[i]
        a = (t_ns - t0) / (t1 - t0)
        return pose7_to_T(pose7_interp(self._p[i - 1][link], self._p[i][link], a))


def _probe_state() -> RobotState:
    ident = np.array([0.0, 0, 0, 1, 0, 0, 0])
    return RobotState(
        seq=0,
        capture_ns=0,
        joint_names=(),
        q=np.zeros(0),
        dq=np.zeros(0),
        base_pose=ident,
        base_velocity=np.zeros(3),
        ee_left=ident,
        ee_right=ident,
        head_pose=ident,
        gripper_widths=np.zeros(2),
    )
