"""Key expressions given on the command line: relative ones are rooted at the robot's prefix; selection by
zenoh's own key-expression semantics."""

from __future__ import annotations

import zenoh

from common.errors import ConfigError
from common.keys import ROOT, Keys


def resolve_key(keys: Keys, expr: str) -> str:
    """``state/robot`` -> ``hommi/@v1/<robot>/state/robot``; ``hommi/...`` as is. Rejects invalid expressions."""
    full = expr if expr.startswith(ROOT.split("/")[0] + "/") else f"{keys.prefix}/{expr.strip('/')}"
    try:
        zenoh.KeyExpr(full)
    except Exception as e:
        raise ConfigError(f"key expression {expr!r} is invalid ({full!r}): {e}") from e
    return full


class KeySelector:
    """Topics included by any of ``include`` (all when empty) and by none of ``exclude``."""

    def __init__(self, keys: Keys, include: list[str], exclude: list[str] | None = None) -> None:
        self.include = [zenoh.KeyExpr(resolve_key(keys, e)) for e in include]
        self.exclude = [zenoh.KeyExpr(resolve_key(keys, e)) for e in exclude or []]
        self._cache: dict[str, bool] = {}

    def __call__(self, topic: str) -> bool:
        hit = self._cache.get(topic)
        if hit is None:
            try:
                k = zenoh.KeyExpr(topic)
            except Exception:
                hit = False
            else:
                inc = not self.include or any(e.intersects(k) for e in self.include)
                hit = inc and not any(e.intersects(k) for e in self.exclude)
            self._cache[topic] = hit
        return hit
