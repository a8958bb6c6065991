"""Model-frame vector layouts: which field sits where in the model's action and proprioception vectors.

Every field is in the latest left-gripper frame. Poses are 9 values (position, then the 6D rotation = first
two columns of R, ``common.geometry``). ``kind`` is the normalisation: ``range`` maps the fitted [min, max] to
[-1, 1], ``identity`` leaves the value alone (6D rotations are already in [-1, 1]).

==============  ==========================================================================================
action space    action vector (per step)
==============  ==========================================================================================
``look_at``     left pose 9, right pose 9, look-at 3, widths 2 = 23 (exactly ``common.action_layout``)
``head_pose``   left pose 9, right pose 9, head pose 9, widths 2 = 29
``grippers``    left pose 9, right pose 9, widths 2 = 20
==============  ==========================================================================================

Proprioception (per observation step): left pose 9, right pose 9, [head pose 9 for ``head_pose``], widths 2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from common import action_layout as wire

NormKind = Literal["range", "identity"]


@dataclass(frozen=True)
class VectorField:
    name: str
    size: int
    kind: NormKind


@dataclass(frozen=True)
class VectorLayout:
    """An ordered list of fields; ``slice(name)`` gives a field's columns."""

    fields: tuple[VectorField, ...]

    @property
    def dim(self) -> int:
        return sum(f.size for f in self.fields)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def slice(self, name: str) -> slice:
        start = 0
        for f in self.fields:
            if f.name == name:
                return slice(start, start + f.size)
            start += f.size
        raise KeyError(f"no field {name!r} in layout {self.names}")

    def has(self, name: str) -> bool:
        return name in self.names

    def kinds(self) -> np.ndarray:
        """Per-column normalisation kind (dim,) of strings."""
        return np.array([f.kind for f in self.fields for _ in range(f.size)])


def _pose(prefix: str) -> tuple[VectorField, VectorField]:
    return VectorField(f"{prefix}_pos", 3, "range"), VectorField(f"{prefix}_rot6d", 6, "identity")


_LEFT, _RIGHT, _HEAD = _pose("left"), _pose("right"), _pose("head")
_LOOK_AT = VectorField("look_at", 3, "range")
_WIDTHS = VectorField("widths", 2, "range")

ACTION_LAYOUTS: dict[str, VectorLayout] = {
    "look_at": VectorLayout((*_LEFT, *_RIGHT, _LOOK_AT, _WIDTHS)),
    "head_pose": VectorLayout((*_LEFT, *_RIGHT, *_HEAD, _WIDTHS)),
    "grippers": VectorLayout((*_LEFT, *_RIGHT, _WIDTHS)),
}


def action_layout(action_space: str) -> VectorLayout:
    return ACTION_LAYOUTS[action_space]


def proprio_layout(with_head_pose: bool) -> VectorLayout:
    head = _HEAD if with_head_pose else ()
    return VectorLayout((*_LEFT, *_RIGHT, *head, _WIDTHS))


def _check_wire_layout() -> None:
    """The ``look_at`` model layout is the wire layout (one source of truth: ``common.action_layout``)."""
    lay = ACTION_LAYOUTS["look_at"]
    for name, sl in wire.FIELDS.items():
        if lay.slice(name) != sl:
            raise AssertionError(f"model layout field {name} {lay.slice(name)} differs from the wire's {sl}")
    if lay.dim != wire.ACTION_DIM:
        raise AssertionError(f"model layout has {lay.dim} columns, the wire {wire.ACTION_DIM}")


_check_wire_layout()

__all__ = ["ACTION_LAYOUTS", "NormKind", "VectorField", "VectorLayout", "action_layout", "proprio_layout"]
