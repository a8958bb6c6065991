"""A zenoh router for single-host runs and tests: a zenoh session in router mode.

zenohd is the production router (``zenohd -c deploy/zenohd.json5``); it cannot be installed on our CI machines,
so this process stands in for it. It routes pub/sub, queries and liveliness, and passes shared memory through.
It has no plugins (no storage, no REST).

    python -m deploy.router --config deploy/sim.yaml      # uses the 'router' section
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

import zenoh
from pydantic import BaseModel, ConfigDict, Field

from common.config import ZenohConfig, read_yaml
from common.errors import HommiError
from common.logging import setup_logging
from common.service import zenoh_config


class RouterConfig(BaseModel):
    """Where the router listens (and which other routers it connects to)."""

    model_config = ConfigDict(extra="forbid")

    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    connect: list[str] = Field(default_factory=list)
    log_level: str = "info"
    shared_memory: bool = True


def load(path: str | None, overrides: list[str]) -> RouterConfig:
    data: dict[str, object] = {}
    if path:
        raw = read_yaml(path)
        # Only the router's own section: the 'common' section holds service fields the router has not.
        data = dict(raw.get("router") or {}) if ("router" in raw or "common" in raw) else raw
    for item in overrides:
        k, _, v = item.partition("=")
        data[k] = [x for x in v.split(",") if x] if k in ("listen", "connect") else v
    return RouterConfig.model_validate(data)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m deploy.router", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML file; its 'router' section (or the whole file) is used")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="listen=tcp/...,tcp/...")
    args = ap.parse_args(argv)
    try:
        cfg = load(args.config, args.set)
    except (HommiError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    log = setup_logging("router", cfg.log_level)
    zc = ZenohConfig(mode="router", listen=cfg.listen, connect=cfg.connect, shared_memory=cfg.shared_memory)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = zenoh.open(zenoh_config(zc))
    log.info("router listening", extra={"listen": cfg.listen, "zid": str(session.info.zid())})
    try:
        while not stop.wait(0.2):
            pass
    finally:
        session.close()
        log.info("router stopped")


if __name__ == "__main__":
    main()
