"""Shift the absolute robot-clock times inside a message (timed replay into live wall-clock services)."""

from __future__ import annotations

from typing import Any

import numpy as np

from common.schemas import Message
from recording.stamps import ABSOLUTE_TIMES


def _shift(v: Any, offset_ns: int) -> Any:
    if isinstance(v, bool):
        return v
    if isinstance(v, int):
        return max(0, v + offset_ns)
    if isinstance(v, np.ndarray):
        return np.maximum(v.astype(np.int64) + offset_ns, 0)
    if isinstance(v, dict):
        return {k: _shift(x, offset_ns) for k, x in v.items()}
    return v


def restamp(msg: Message, offset_ns: int) -> Message:
    """``msg`` with every absolute time (``stamps.ABSOLUTE_TIMES``) moved by ``offset_ns``; durations unchanged."""
    fields = ABSOLUTE_TIMES.get(msg.SCHEMA, ())
    if not fields or offset_ns == 0:
        return msg
    return msg.model_copy(update={f: _shift(getattr(msg, f), offset_ns) for f in fields})
