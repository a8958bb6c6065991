"""A zenoh router for single-host runs, tests and the robot when zenohd is not installed: a zenoh session in
router mode.

zenohd is the production router (``zenohd -c deploy/zenohd.json5``); it cannot be installed on our CI machines,
so this process stands in for it. It routes pub/sub, queries and liveliness, and passes shared memory through.
It has no plugins (no storage, no REST).

With ``tls`` it accepts only mTLS links (certificates from ``make certs``); with ``acl`` it enforces the access
control of ``deploy.acl`` (deny by default, subjects = certificate common names), logs every denial and every
rejected handshake (``deploy.zenoh_audit``) and answers ``health/<robot>/router`` with their counters.

    python -m deploy.router --config deploy/sim.yaml      # uses the 'router' section (robot_id from 'common')
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import logging
import os
import signal
import sys
import threading
import time
from typing import Any

import zenoh
from pydantic import BaseModel, ConfigDict, Field

from common.config import TlsConfig, ZenohConfig, read_yaml
from common.errors import HommiError
from common.keys import Keys
from common.logging import setup_logging
from common.schemas import Health
from common.service import exit_now, reply_with, zenoh_config
from deploy.acl import build_acl
from deploy.zenoh_audit import ZenohLogAudit


class AclConfig(BaseModel):
    """Access control on this router (``deploy.acl``): deny by default, rights by certificate CN."""

    model_config = ConfigDict(extra="forbid")

    enabled: bool = True
    clients: list[str] = Field(default_factory=lambda: ["bridge"], description="policy client ids bridges may use")


class RouterConfig(BaseModel):
    """Where the router listens (and which other routers it connects to)."""

    model_config = ConfigDict(extra="forbid")

    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    connect: list[str] = Field(default_factory=list)
    log_level: str = "info"
    shared_memory: bool = True
    lease_ms: int = Field(default=10_000, ge=500, description="a silent client is dropped after this")
    tls: TlsConfig | None = Field(default=None, description="mTLS on every link ({service} = router)")
    acl: AclConfig | None = Field(default=None, description="access control (needs tls: subjects are cert CNs)")
    robot_id: str = "rby1"


def load(path: str | None, overrides: list[str]) -> RouterConfig:
    data: dict[str, Any] = {}
    if path:
        raw = read_yaml(path)
        # Only the router's own section: the 'common' section holds service fields the router has not.
        data = dict(raw.get("router") or {}) if ("router" in raw or "common" in raw) else raw
        common = raw.get("common") or {}
        if "robot_id" in common and "robot_id" not in data:
            data["robot_id"] = common["robot_id"]
    for item in overrides:
        k, _, v = item.partition("=")
        if k in ("listen", "connect"):
            data[k] = [x for x in v.split(",") if x]
        elif k in ("tls", "acl"):
            import yaml

            data[k] = yaml.safe_load(v)
        else:
            data[k] = v
    cfg = RouterConfig.model_validate(data)
    if cfg.acl is not None and cfg.acl.enabled and cfg.tls is None:
        raise HommiError("router.acl needs router.tls: ACL subjects are certificate common names")
    return cfg


def router_zenoh_config(cfg: RouterConfig) -> zenoh.Config:
    zc = ZenohConfig(
        mode="router",
        listen=cfg.listen,
        connect=cfg.connect,
        shared_memory=cfg.shared_memory,
        lease_ms=cfg.lease_ms,
        tls=cfg.tls,
    )
    z = zenoh_config(zc, "router")
    if cfg.acl is not None and cfg.acl.enabled:
        z.insert_json5("access_control", json.dumps(build_acl(cfg.robot_id, tuple(cfg.acl.clients))))
    return z


class _LogPipe:
    """fd 1 (where zenoh writes its log) -> a pipe read line by line on a thread."""

    def __init__(self, sink: ZenohLogAudit, raw_path: str | None = None) -> None:
        self.sink = sink
        self._raw = open(raw_path, "ab") if raw_path else None  # noqa: SIM115 - closed in close()
        r, w = os.pipe()
        # A full pipe must never block zenoh's threads: the write end is non-blocking (zenoh drops a log line
        # instead of stalling the router) and large; the reader below never raises.
        os.set_blocking(w, False)
        with contextlib.suppress(OSError, AttributeError):
            fcntl.fcntl(w, fcntl.F_SETPIPE_SZ, 1 << 20)
        self._stdout = os.dup(1)
        os.dup2(w, 1)
        os.close(w)
        self._r = r
        self.thread = threading.Thread(target=self._run, name="zenoh-log", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(self._r, 1 << 16)
            except OSError:
                return
            if not chunk:
                return
            if self._raw is not None:
                self._raw.write(chunk)
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for ln in lines:
                # cheap pre-filter: nearly all lines are cached decisions about allowed messages
                if b"Using cached result" in ln and b"unauthorized" not in ln:
                    continue
                try:
                    self.sink.feed(ln.decode("utf-8", "replace"))
                except Exception as e:  # the reader must outlive any bad line
                    logging.getLogger("hommi.router").error("audit failed on a log line", extra={"error": str(e)})

    def close(self) -> None:
        sys.stdout.flush()
        os.dup2(self._stdout, 1)  # closes the pipe's write end: the reader sees EOF
        self.thread.join(1.0)
        if self._raw is not None:
            self._raw.close()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m deploy.router", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML file; its 'router' section (or the whole file) is used")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="listen=tcp/...,tcp/...")
    args = ap.parse_args(argv)
    try:
        cfg = load(args.config, args.set)
        zcfg = router_zenoh_config(cfg)
    except (HommiError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    log = setup_logging("router", cfg.log_level)
    keys = Keys(cfg.robot_id)
    zlog = logging.getLogger("hommi.router.zenoh")
    audit = ZenohLogAudit(prefix=keys.prefix + "/", on_other=lambda line: zlog.warning(line[:500]))
    pipe = None
    if cfg.acl is not None or cfg.tls is not None:
        # HOMMI_ROUTER_ZENOH_LOG=file keeps zenoh's raw log too (every allowed message at TRACE: debugging only)
        pipe = _LogPipe(audit, os.environ.get("HOMMI_ROUTER_ZENOH_LOG"))
        zenoh.init_log_from_env_or("warn,zenoh::net::routing::interceptor::access_control=trace")
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    started = time.monotonic()
    session = zenoh.open(zcfg)

    def health() -> Health:
        return Health(
            service="router",
            state="ready",
            uptime_s=time.monotonic() - started,
            t_ns=time.monotonic_ns(),
            counters=audit.counters(),
            metrics={"clients": float(len(list(session.info.peers_zid())) + len(list(session.info.routers_zid())))},
        )

    q = session.declare_queryable(keys.health("router"), lambda query: reply_with(query, health))
    log.info(
        "router listening",
        extra={
            "listen": cfg.listen,
            "zid": str(session.info.zid()),
            "tls": cfg.tls is not None,
            "acl": cfg.acl is not None and cfg.acl.enabled,
        },
    )
    try:
        while not stop.wait(0.2):
            pass
    finally:
        with contextlib.suppress(Exception):
            q.undeclare()
        session.close()
        log.info("router stopped", extra={"counters": audit.counters()})
        if pipe is not None:
            pipe.close()
    exit_now(0)  # session closed, log pipe drained: skip the interpreter's finalisation


if __name__ == "__main__":
    main()
