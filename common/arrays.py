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


@dataclass(frozen=True)
class ArraySpec:
    dtype: str
    shape: tuple[int | None, ...] | None = None
    finite: bool = True
    unit_quat: bool = False  # last axis holds a 7-vector pose (x y z qw qx qy qz) whose quaternion is unit

    def __post_init__(self) -> None:
        # parsed once: ``validate`` runs for every array of every message off the wire
        object.__setattr__(self, "_allowed", tuple(np.dtype(d) for d in self.dtype.split("|")))

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.with_info_plain_validator_function(
            self.validate,
            serialization=core_schema.plain_serializer_function_ser_schema(lambda a: a, when_used="always"),
        )

    def validate(self, value: Any, info: ValidationInfo) -> np.ndarray:
        allowed: tuple[np.dtype[Any], ...] = self._allowed  # type: ignore[attr-defined]
        want = allowed[0]
        wire = bool(info.context and info.context.get("wire"))
        if isinstance(value, np.ndarray):
            if value.dtype in allowed:
                want = value.dtype
            else:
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
            if wire:
                raise PydanticCustomError("array_type", "expected an ndarray, got {got}", {"got": type(value).__name__})
            try:
                value = np.asarray(value, dtype=want)
            except (TypeError, ValueError) as e:
                raise PydanticCustomError("array_type", "not convertible to an array: {err}", {"err": str(e)}) from e
        if self.shape is not None:
            ok = value.ndim == len(self.shape) and all(
                s is None or s == d for s, d in zip(self.shape, value.shape, strict=True)
            )
            if not ok:
                want_shape = "(" + ", ".join("N" if s is None else str(s) for s in self.shape) + ")"
                raise PydanticCustomError(
                    "array_shape",
                    "expected shape {want}, got {got}",
                    {"want": want_shape, "got": str(value.shape)},
                )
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
            if value.size and np.any(np.abs(n - 1.0) > 1e-3):
                raise PydanticCustomError(
                    "pose_quat",
                    "quaternion (qw qx qy qz) must have unit norm, got norm {n}",
                    {"n": float(np.max(n))},
                )
        return value


def Arr(dtype: str, shape: tuple[int | None, ...] | None = None, *, finite: bool = True) -> Any:
    return Annotated[np.ndarray, ArraySpec(dtype, shape, finite)]


# Common field types.
Vec2 = Annotated[np.ndarray, ArraySpec("float64", (2,))]
Vec3 = Annotated[np.ndarray, ArraySpec("float64", (3,))]
VecN = Annotated[np.ndarray, ArraySpec("float64", (None,))]
Pose7 = Annotated[np.ndarray, ArraySpec("float64", (7,), unit_quat=True)]
"""A pose ``(x, y, z, qw, qx, qy, qz)``."""
Pose7Seq = Annotated[np.ndarray, ArraySpec("float64", (None, 7), unit_quat=True)]
