"""Windowed latency statistics (p50/p95/p99 over the last N samples, warm-up excluded)."""

from __future__ import annotations

from collections import deque

import numpy as np

_QS = (50.0, 95.0, 99.0)


class Window:
    """Last ``size`` samples after skipping the first ``skip`` (warm-up)."""

    def __init__(self, size: int = 200, skip: int = 0) -> None:
        self._d: deque[float] = deque(maxlen=size)
        self._skip = skip
        self.count = 0

    def add(self, x: float) -> None:
        self.count += 1
        if self.count > self._skip:
            self._d.append(float(x))

    def __len__(self) -> int:
        return len(self._d)

    def pct(self, q: float) -> float:
        return float(np.percentile(np.fromiter(self._d, float), q)) if self._d else float("nan")

    def mean(self) -> float:
        return float(np.fromiter(self._d, float).mean()) if self._d else float("nan")

    def summary(self, prefix: str) -> dict[str, float]:
        if not self._d:
            return {}
        a = np.fromiter(self._d, float)
        # one call for the three percentiles: one partition of the window instead of three (the same values)
        p50, p95, p99 = np.percentile(a, _QS).tolist()
        return {
            f"{prefix}_p50": p50,
            f"{prefix}_p95": p95,
            f"{prefix}_p99": p99,
            f"{prefix}_max": float(a.max()),
        }
