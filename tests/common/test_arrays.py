"""``ArraySpec.validate``: the plain-Python pre-check of small float arrays accepts exactly what the numpy checks
accept, and rejects with the same errors (it hands every array it does not accept to them)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict, ValidationError

from common import arrays
from common.arrays import Arr, Pose7, Pose7Seq, Vec3


class _M(BaseModel):
    model_config = ConfigDict(arbitrary_types_allowed=True)
    pose: Pose7 | None = None
    poses: Pose7Seq | None = None
    vec: Vec3 | None = None
    f32: Arr("float32", (None, 3)) | None = None  # type: ignore[valid-type]
    loose: Arr("float64", (None,), finite=False) | None = None  # type: ignore[valid-type]


def _outcome(field: str, value: np.ndarray, monkeypatch: pytest.MonkeyPatch, small: int) -> str:
    monkeypatch.setattr(arrays, "SMALL", small)
    try:
        got = getattr(_M.model_validate({field: value}, context={"wire": True}), field)
    except ValidationError as e:
        return "error: " + "; ".join(f"{err['type']} {err['msg']}" for err in e.errors())
    assert got is value  # validated in place, never copied
    return "ok"


def _cases() -> list[tuple[str, np.ndarray]]:
    rng = np.random.default_rng(7)
    out: list[tuple[str, np.ndarray]] = []
    for _ in range(300):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        # norms right at the tolerance, inside and outside it
        scale = 1.0 + rng.choice([-1, 1]) * rng.choice([0.0, 1e-4, 1e-3 - 1e-12, 1e-3, 1e-3 + 1e-12, 2e-3, 0.5])
        pose = np.concatenate([rng.normal(size=3), q * scale])
        out.append(("pose", pose))
        out.append(("poses", np.stack([pose, np.concatenate([rng.normal(size=3), q])])))
    bad = np.array([0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0])
    for i in range(7):
        for v in (math.nan, math.inf, -math.inf):
            b = bad.copy()
            b[i] = v
            out += [("pose", b), ("poses", np.stack([bad, b]))]
    out += [("poses", np.zeros((0, 7))), ("poses", np.tile(bad, (20, 1))), ("poses", np.tile(bad, (3, 1))[:, ::1])]
    out += [("vec", np.array([1.0, math.nan, 2.0])), ("vec", np.array([1.0, 1e308, -1e308])), ("vec", np.ones(3))]
    # the pre-check sums the elements: finite ones whose sum overflows go to numpy (accepted); opposite infinities
    # sum to NaN (rejected), one infinity among huge finite values of the other sign too
    out += [("vec", np.array([1e308, 1e308, 1.0])), ("vec", np.array([math.inf, -math.inf, 1.0]))]
    out += [("vec", np.array([-1e308, -1e308, math.inf])), ("loose", np.array([math.inf, -math.inf]))]
    out += [("poses", np.stack([bad, bad, np.array([0.0, 0.0, 0.0, 0.0, 1.0 + 2e-3, 0.0, 0.0])]))]
    out += [("f32", np.array([[1, 2, np.inf]], np.float32)), ("f32", np.ones((30, 3), np.float32))]
    out += [("f32", np.ones((5, 3), np.float32)), ("loose", np.array([math.nan, 1.0])), ("loose", np.ones(4))]
    return out


@pytest.mark.parametrize("chunk", range(4))
def test_small_precheck_matches_numpy_checks(chunk: int, monkeypatch: pytest.MonkeyPatch) -> None:
    cases = _cases()[chunk::4]
    seen = set()
    for field, value in cases:
        fast = _outcome(field, value, monkeypatch, 64)
        slow = _outcome(field, value, monkeypatch, 0)  # the pre-check off: numpy checks only
        assert fast == slow, (field, value.tolist())
        seen.add(fast.split(" ")[1] if fast != "ok" else "ok")
    assert {"ok", "array_finite", "pose_quat"} <= seen  # the cases exercise every outcome


def test_precheck_is_used_and_rejects_nothing_itself() -> None:
    spec = arrays.ArraySpec("float64", (None, 7), unit_quat=True)
    good = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (2, 1))
    assert spec._small_ok(good)
    near = good.copy()
    near[0, 3] = 1.0 + 1e-3  # exactly at the tolerance: left to the numpy check
    assert not spec._small_ok(near)
    assert _M.model_validate({"poses": near}, context={"wire": True}).poses is near
    assert not spec._small_ok(good.astype(np.float32))  # the quaternion pre-check is float64 only
