"""Typed numpy array fields for pydantic models.

``Arr(dtype, shape)`` is an ``Annotated[np.ndarray, ...]`` field type: the shape may use ``None`` for any
length. Values coming off the wire (validated with ``context={"wire": True}``) must match the dtype exactly;
values built in code are cast. Float arrays must be finite unless ``finite=False``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from pydantic import GetCoreSchemaHandler, ValidationInfo
from pydantic_core import PydanticCustomError, core_schema

_MIN = np.minimum.reduce
_MAX = np.maximum.reduce
SMALL = 64  # float arrays up to this many elements are pre-checked in plain Python (below)
_QUAT_TOL = 1e-3
_QUAT_FAST_TOL = _QUAT_TOL - 1e-9  # the pre-check's margin: it never accepts what the numpy check would reject


@dataclass(frozen=True)
class ArraySpec:
    dtype: str
    shape: tuple[int | None, ...] | None = None
    finite: bool = True
    unit_quat: bool = False  # last axis holds a 7-vector pose (x y z qw qx qy qz) whose quaternion is unit

    def __post_init__(self) -> None:
        # parsed once: ``validate`` runs for every array of every message off the wire
        object.__setattr__(self, "_allowed", tuple(np.dtype(d) for d in self.dtype.split("|")))
        fixed = () if self.shape is None else tuple((i, s) for i, s in enumerate(self.shape) if s is not None)
        object.__setattr__(self, "_fixed", fixed)
        # a shape without a free axis is compared in one go (one tuple comparison instead of a loop per array)
        exact = self.shape if self.shape is not None and None not in self.shape else None
        object.__setattr__(self, "_exact", exact)

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.with_info_plain_validator_function(
            self.validate,
            serialization=core_schema.plain_serializer_function_ser_schema(lambda a: a, when_used="always"),
        )

    def validate(self, value: Any, info: ValidationInfo) -> np.ndarray:
        allowed: tuple[np.dtype[Any], ...] = self._allowed  # type: ignore[attr-defined]
        want = allowed[0]
        if isinstance(value, np.ndarray):
            if value.dtype in allowed:
                want = value.dtype
            else:
                wire = bool(info.context and info.context.get("wire"))
                if wire or len(allowed) > 1:
                    raise PydanticCustomError(
                        "array_dtype",
                        "expected dtype {want}, got {got}",
                        {"want": self.dtype, "got": str(value.dtype)},
                    )
                if not np.can_cast(value.dtype, want, casting="same_kind"):
                    raise PydanticCustomError(
                        "array_dtype",
                        "cannot cast dtype {got} to {want}",
                        {"want": str(want), "got": str(value.dtype)},
                    )
                value = value.astype(want)
        else:
            if info.context and info.context.get("wire"):
                raise PydanticCustomError("array_type", "expected an ndarray, got {got}", {"got": type(value).__name__})
            try:
                value = np.asarray(value, dtype=want)
            except (TypeError, ValueError) as e:
                raise PydanticCustomError("array_type", "not convertible to an array: {err}", {"err": str(e)}) from e
        exact: tuple[int, ...] | None = self._exact  # type: ignore[attr-defined]
        bad_shape = (
            value.shape != exact if exact is not None else self.shape is not None and not self._shape_ok(value.shape)
        )
        if bad_shape:
            want_shape = "(" + ", ".join("N" if s is None else str(s) for s in self.shape) + ")"
            raise PydanticCustomError(
                "array_shape",
                "expected shape {want}, got {got}",
                {"want": want_shape, "got": str(value.shape)},
            )
        if want.kind == "f" and (self.finite or self.unit_quat) and 0 < value.size <= SMALL and self._small_ok(value):
            return value  # the checks below would pass
        # min and max are NaN if any element is, +-inf if any is: two reductions, no (N,) bool temporary (the ufunc
        # methods directly: ndarray.min/max add a Python wrapper per call, most arrays here are small)
        if (
            self.finite
            and want.kind == "f"
            and value.size
            and not (math.isfinite(_MIN(value, axis=None)) and math.isfinite(_MAX(value, axis=None)))
        ):
            raise PydanticCustomError("array_finite", "contains NaN or inf", {})
        if self.unit_quat:
            q = value[..., 3:7]
            n = np.sqrt(np.add.reduce(q * q, axis=-1))  # what np.linalg.norm(q, axis=-1) computes
            if value.size and np.any(np.abs(n - 1.0) > _QUAT_TOL):
                raise PydanticCustomError(
                    "pose_quat",
                    "quaternion (qw qx qy qz) must have unit norm, got norm {n}",
                    {"n": float(np.max(n))},
                )
        return value

    def _shape_ok(self, shape: tuple[int, ...]) -> bool:
        if len(shape) != len(self.shape):  # type: ignore[arg-type]  # only called with a shape
            return False
        return all(shape[i] == s for i, s in self._fixed)  # type: ignore[attr-defined]

    def _small_ok(self, value: np.ndarray) -> bool:
        """A plain-Python pre-check of a small float array (a handful of numpy calls on a (2, 7) pose array cost
        more than looking at its 14 numbers): True only if the numpy checks in ``validate`` accept it too (same
        finiteness test; the quaternion norm in float64 with a 1e-9 margin on the tolerance for the summation
        order). False sends the array through those checks, which accept it or raise their error."""
        if self.unit_quat and (value.dtype != np.float64 or value.shape[-1] != 7):
            return False
        flat = value.reshape(-1).tolist()
        # A NaN or an infinity anywhere makes the float sum NaN or infinite (a finite sum proves every element is
        # finite; finite elements that overflow it fall through to the numpy check, which accepts them).
        if self.finite and not math.isfinite(sum(flat)):
            return False
        if self.unit_quat:
            for i in range(3, len(flat), 7):
                a, b, c, d = flat[i : i + 4]
                if not abs(math.sqrt(a * a + b * b + c * c + d * d) - 1.0) <= _QUAT_FAST_TOL:
                    return False
        return True


def Arr(dtype: str, shape: tuple[int | None, ...] | None = None, *, finite: bool = True) -> Any:
    return Annotated[np.ndarray, ArraySpec(dtype, shape, finite)]


# Common field types.
Vec2 = Annotated[np.ndarray, ArraySpec("float64", (2,))]
Vec3 = Annotated[np.ndarray, ArraySpec("float64", (3,))]
VecN = Annotated[np.ndarray, ArraySpec("float64", (None,))]
Pose7 = Annotated[np.ndarray, ArraySpec("float64", (7,), unit_quat=True)]
"""A pose ``(x, y, z, qw, qx, qy, qz)``."""
Pose7Seq = Annotated[np.ndarray, ArraySpec("float64", (None, 7), unit_quat=True)]
