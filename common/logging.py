"""Structured log lines: one JSON object per line with service, level, event and fields."""

from __future__ import annotations

import json
import logging
import sys
import time
from typing import Any

_RESERVED = set(logging.LogRecord("", 0, "", 0, "", (), None).__dict__) | {"message", "asctime"}


class JsonFormatter(logging.Formatter):
    """Render a record as ``{"t": ..., "service": ..., "level": ..., "event": ..., **fields}``."""

    def __init__(self, service: str) -> None:
        super().__init__()
        self.service = service

    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "t": round(time.time(), 6),
            "service": self.service,
            "level": record.levelname.lower(),
            "event": record.getMessage(),
        }
        for k, v in record.__dict__.items():
            if k not in _RESERVED and not k.startswith("_"):
                out[k] = v
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def setup_logging(service: str, level: str = "info") -> logging.Logger:
    """Configure the root logger to write JSON lines to stderr and return the service logger."""
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonFormatter(service))
    root.addHandler(handler)
    root.setLevel(level.upper())
    return logging.getLogger(f"hommi.{service}")


def get_logger(name: str) -> logging.Logger:
    return logging.getLogger(f"hommi.{name}")


class RepeatedWarnings:
    """Warnings about an event that may repeat at a peer's rate (hostile or broken input): per ``kind``, the first
    ``first`` lines, then every ``every``-th, each with its running ``count`` (the event's counter counts all)."""

    def __init__(self, logger: logging.Logger, first: int = 5, every: int = 100) -> None:
        self.logger = logger
        self.first = first
        self.every = every
        self.seen: dict[str, int] = {}

    def warn(self, kind: str, text: str, **extra: Any) -> bool:
        """Count one ``kind`` event; log ``text`` with ``extra`` if it is one of those shown. True if logged."""
        n = self.seen.get(kind, 0) + 1
        self.seen[kind] = n
        if n <= self.first or n % self.every == 0:
            self.logger.warning(text, extra={"kind": kind, "count": n, **extra})
            return True
        return False
