"""The rby1-sdk boundary: the lazy import, and the SDK's joint layout mapped onto ours.

``rby1_sdk`` (extra ``robot``: ``pip install 'hommi-runtime[robot]'``) is imported only when a driver starts, so
the rest of the project (and ``--print-config``) works without it. Tests pass a fake module with the same names
(``tests/drivers/fake_rby1_sdk.py``) wherever this module's functions take ``rby``.

Model M (``rby.Model_M``): 26 DoF = wheel_fr, wheel_fl, wheel_rr, wheel_rl (0-3), torso_0..5 (4-9), right_arm_0..6
(10-16), left_arm_0..6 (17-23), head_0..1 (24-25). Body commands are 20 positions in torso | right | left order.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from common.errors import HommiError, options
from common.robot_model import COMMAND_JOINTS, SDK_NAMES, TORSO

I64 = NDArray[np.int64]


class SdkMissing(HommiError):
    """rby1-sdk is not installed."""


def import_sdk(name: str = "rby1_sdk") -> ModuleType:
    """``import rby1_sdk`` with an error that says how to get it."""
    try:
        return importlib.import_module(name)
    except ImportError as e:
        raise SdkMissing(
            f"the RB-Y1 driver needs rby1-sdk 0.10 ({e}); install the 'robot' extra: pip install -e '.[robot]'"
        ) from e


@dataclass(frozen=True)
class JointLayout:
    """Where our joints sit in the SDK's state vectors (``robot.model()``), checked by name.

    ``state_index[i]`` is the SDK index of ``COMMAND_JOINTS[i]``; ``torso/right/left/head`` are positions into
    ``COMMAND_JOINTS`` in the order the SDK's component commands take them.
    """

    dof: int
    state_index: I64  # (22,) SDK index of each COMMAND_JOINTS entry
    wheels: I64  # (4,) SDK indices of the wheels
    torso: I64  # (6,) indices into COMMAND_JOINTS
    right_arm: I64  # (7,)
    left_arm: I64  # (7,)
    head: I64  # (2,)

    @staticmethod
    def of(model: Any) -> JointLayout:
        names = list(model.robot_joint_names)
        ours = [SDK_NAMES.joint(j) for j in COMMAND_JOINTS]
        missing = [n for n in [*ours, *SDK_NAMES.wheels] if n not in names]
        if missing:
            raise HommiError(f"the robot's model lacks joints {missing}; it has {options(names)}")
        state_index = np.array([names.index(n) for n in ours], dtype=np.int64)
        for group, idx in (
            ("torso", model.torso_idx),
            ("right_arm", model.right_arm_idx),
            ("left_arm", model.left_arm_idx),
            ("head", model.head_idx),
        ):
            got = [names[i] for i in idx]
            if group == "torso":
                want = [SDK_NAMES.joint(j) for j in TORSO]
            elif group == "head":
                want = [SDK_NAMES.joint(j) for j in ("head_0", "head_1")]
            else:
                want = [SDK_NAMES.joint(f"{group}_{k}") for k in range(7)]
            if got != want:
                raise HommiError(f"SDK {group}_idx names {got}, expected {want}")

        def pos(prefix: str, n: int) -> I64:
            return np.array([COMMAND_JOINTS.index(f"{prefix}_{k}") for k in range(n)], dtype=np.int64)

        return JointLayout(
            dof=len(names),
            state_index=state_index,
            wheels=np.array([names.index(w) for w in SDK_NAMES.wheels], dtype=np.int64),
            torso=pos("torso", 6),
            right_arm=pos("right_arm", 7),
            left_arm=pos("left_arm", 7),
            head=pos("head", 2),
        )

    def ours(self, sdk_vector: Any) -> NDArray[np.float64]:
        """An SDK per-joint vector (DOF,) in COMMAND_JOINTS order."""
        v = np.asarray(sdk_vector, dtype=np.float64).reshape(-1)
        if v.shape != (self.dof,):
            raise HommiError(f"SDK state vector has {v.shape[0]} entries, the model {self.dof}")
        return v[self.state_index]
