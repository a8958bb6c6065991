"""``RecordingSpy``: stands in for ``rerun.RecordingStream`` in drawing tests and keeps every ``log`` call with the
timeline values in force, so a test can read back what was drawn where (the archetypes are real rerun objects)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Logged:
    path: str
    entity: Any
    static: bool
    time: dict[str, Any]


def values(batch: Any) -> list[Any]:
    """A rerun component batch as Python values (None for an absent component)."""
    return [] if batch is None else batch.as_arrow_array().to_pylist()


def array(batch: Any) -> np.ndarray:
    return np.asarray(values(batch), dtype=np.float64)


class RecordingSpy:
    def __init__(self) -> None:
        self.calls: list[Logged] = []
        self.time: dict[str, Any] = {}

    def log(self, path: str, entity: Any, *extra: Any, static: bool = False) -> None:
        self.calls.append(Logged(path, entity, static, dict(self.time)))

    def set_time(self, timeline: str, **value: Any) -> None:
        self.time[timeline] = next(v for v in value.values() if v is not None)

    def paths(self) -> set[str]:
        return {c.path for c in self.calls}

    def at(self, path: str, kind: type | None = None) -> list[Logged]:
        return [c for c in self.calls if c.path == path and (kind is None or isinstance(c.entity, kind))]

    def last(self, path: str, kind: type | None = None) -> Any:
        found = self.at(path, kind)
        if not found:
            what = f" of {kind.__name__}" if kind else ""
            raise KeyError(f"nothing{what} logged at {path!r}; have {sorted(self.paths())}")
        return found[-1].entity

    def texts(self, prefix: str = "events") -> list[tuple[str, str]]:
        """(level, text) of every TextLog under ``prefix``."""
        import rerun as rr

        out = []
        for c in self.calls:
            if c.path.startswith(prefix) and isinstance(c.entity, rr.TextLog):
                out.append((values(c.entity.level)[0], values(c.entity.text)[0]))
        return out
