"""Head-task mode (``WbcConfig.head_task``; the paper's rgb_only baseline): a WbcTarget with ``head_pose`` is tracked
as an SE(3) task on the head with the neck in the IK, and a 6-DoF head pose a 2-DoF neck cannot reach pulls the
body and degrades hand tracking (the paper's reason for the separate look-at neck)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.errors import ModelError
from common.geometry import quat_angle, quat_mul
from common.schemas import WbcTarget
from services.wbc.config import WbcConfig
from services.wbc.controller import WholeBodyController
from services.wbc.ik_model import IkModel, build_ik_model
from services.wbc.plant import KinematicPlant
from services.wbc.rollout import rollout
from tests.wbc.helpers import constant_stream, shifted

HEAD = {"enabled": True}


@pytest.fixture(scope="module")
def ik_neck(mjcf_path: Path) -> IkModel:
    return build_ik_model(str(mjcf_path), keep_neck=True)


def _with_head(stream: list[WbcTarget], head: np.ndarray) -> list[WbcTarget]:
    return [t.model_copy(update={"head_pose": head}) for t in stream]


def _run(ik: IkModel, head: np.ndarray | None, **cfg: object) -> tuple[WholeBodyController, KinematicPlant, float]:
    ctrl = WholeBodyController(WbcConfig(**cfg), ik)  # type: ignore[arg-type]
    plant = KinematicPlant(ik)
    s = plant.state(0)
    stream = constant_stream(np.array(s.ee_left), np.array(s.ee_right), 2.0)
    if head is not None:
        stream = _with_head(stream, head)
    log = rollout(ctrl, plant, stream, 200)
    return ctrl, plant, float(np.nanmax(log.pos_err_mm))


def test_the_model_keeps_the_neck_only_in_head_task_mode(ik: IkModel, ik_neck: IkModel) -> None:
    assert ik.nv == 23 and ik.neck_dofadr is None
    assert ik_neck.nv == 25 and ik_neck.neck_dofadr is not None
    with pytest.raises(ModelError, match=r"head_task\.enabled"):
        WholeBodyController(WbcConfig(head_task=HEAD), ik)  # type: ignore[arg-type]


def test_a_reachable_head_pose_is_tracked_by_the_neck(ik_neck: IkModel) -> None:
    """The head turned 0.25 rad about the vertical: the neck follows, the hands stay on target."""
    s0 = KinematicPlant(ik_neck).state(0)
    head = np.array(s0.head_pose, dtype=np.float64)
    yaw = np.array([np.cos(0.125), 0.0, 0.0, np.sin(0.125)])
    head[3:] = quat_mul(yaw, head[3:])
    ctrl, plant, hand_err = _run(ik_neck, head, head_task=HEAD)
    s = plant.state(0)
    assert np.degrees(quat_angle(np.asarray(s.head_pose)[3:], head[3:])) < 1.0
    assert plant.neck_q[0] == pytest.approx(0.25, abs=0.02)
    assert ctrl.counters["head_task_ticks"] > 150 and ctrl.counters["violations"] == 0
    assert hand_err < 2.0


def test_an_infeasible_head_pose_degrades_hand_tracking(ik_neck: IkModel) -> None:
    """The paper's failure mode: a head 15 cm higher and 15 cm forward (a human's head motion, not a pan-tilt
    neck's) drags the torso, and the hands leave their targets; the look-at mode on the same stream does not."""
    s0 = KinematicPlant(ik_neck).state(0)
    head = shifted(np.array(s0.head_pose, dtype=np.float64), dx=0.15, dz=0.15)
    _, _, err_lookat = _run(ik_neck, None, head_task=HEAD)
    ctrl, _, err_head = _run(ik_neck, head, head_task=HEAD)
    assert err_lookat < 0.5
    assert err_head > 5.0 and err_head > 10 * err_lookat
    assert ctrl.counters["violations"] == 0 and ctrl.counters["infeasible"] == 0


def test_a_head_pose_without_head_task_mode_is_ignored_and_counted(ik: IkModel) -> None:
    s0 = KinematicPlant(ik).state(0)
    ctrl, _, err = _run(ik, np.array(s0.head_pose, dtype=np.float64))
    assert ctrl.counters["head_pose_ignored"] > 150 and ctrl.counters["head_task_ticks"] == 0
    assert err < 0.5
