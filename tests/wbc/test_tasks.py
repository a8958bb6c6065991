"""The custom tasks agree with the mink tasks they stand in for (residuals on random configurations)."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from services.wbc.ik_model import IkModel
from services.wbc.tasks import CurrentPostureTask, NominalPostureTask


def _random_cfg(ik: IkModel, seed: int) -> mink.Configuration:
    rng = np.random.default_rng(seed)
    q = ik.q_from(rng.normal(size=3), rng.uniform(ik.body_lower, ik.body_upper))
    return mink.Configuration(ik.model, q)


@pytest.mark.parametrize("seed", [0, 1])
def test_nominal_posture_task_equals_minks_posture_task(ik: IkModel, seed: int) -> None:
    rng = np.random.default_rng(10 + seed)
    cost = rng.uniform(0, 100, ik.nv)
    target = ik.q_from(np.zeros(3), rng.uniform(ik.body_lower, ik.body_upper))
    ours, theirs = NominalPostureTask(ik.model, cost, gain=0.7), mink.PostureTask(ik.model, cost, gain=0.7)
    ours.set_target(target)
    theirs.set_target(target)
    cfg = _random_cfg(ik, seed)
    for a, b in zip(ours.compute_qp_residual(cfg), theirs.compute_qp_residual(cfg), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_current_posture_task_equals_minks_damping_task(ik: IkModel) -> None:
    cost = np.linspace(1, 50, ik.nv)
    cfg = _random_cfg(ik, 3)
    ours, theirs = CurrentPostureTask(ik.model, cost), mink.DampingTask(ik.model, cost)
    for a, b in zip(ours.compute_qp_residual(cfg), theirs.compute_qp_residual(cfg), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_nominal_posture_needs_a_target(ik: IkModel) -> None:
    with pytest.raises(mink.TargetNotSet):
        NominalPostureTask(ik.model, np.ones(ik.nv)).compute_error(_random_cfg(ik, 0))
