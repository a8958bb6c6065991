"""Helpers for tests over mTLS + ACL: a development PKI in a temp folder, a secure router process, sessions."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import yaml
import zenoh

from common.config import TlsConfig, ZenohConfig
from common.service import zenoh_config
from deploy.certs import DEFAULT_NAMES, generate
from tests.integration.procs import proc, wait_port

#: identities with no ACL role (same CA) and one certificate from another CA
STRANGER = "intruder"


def make_pki(root: Path) -> Path:
    """``root/certs`` (our CA, every role + a stranger) and ``root/other`` (a second CA with a 'wbc' leaf)."""
    certs = root / "certs"
    if not (certs / "ca.pem").is_file():
        generate(certs, (*DEFAULT_NAMES, STRANGER))
        generate(root / "other", ("wbc",))
    return certs


def tls(certs: Path, name: str | None = None) -> TlsConfig:
    """mTLS settings; ``name`` pins one identity, None leaves ``{service}`` for the process to fill."""
    n = name or "{service}"
    return TlsConfig(ca=str(certs / "ca.pem"), cert=str(certs / f"{n}.pem"), key=str(certs / f"{n}.key"))


def router_yaml(tmp: Path, port: int, certs: Path, *, acl: bool = True, listen: str | None = None) -> Path:
    cfg = {
        "common": {"robot_id": "rby1"},
        "router": {
            "listen": [listen or f"tls/127.0.0.1:{port}"],
            "lease_ms": 1000,
            "tls": tls(certs).model_dump(),
            **({"acl": {"clients": ["bridge"]}} if acl else {}),
        },
    }
    p = tmp / f"router_{port}.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


@contextlib.contextmanager
def secure_router(tmp: Path, port: int, certs: Path, *, acl: bool = True) -> Iterator[object]:
    with proc(["-m", "deploy.router", "--config", str(router_yaml(tmp, port, certs, acl=acl))]) as p:
        wait_port(port)
        yield p


def client_cfg(port: int, certs: Path | None, name: str | None, **kw: object) -> ZenohConfig:
    if certs is None:
        return ZenohConfig(mode="client", connect=[f"tls/127.0.0.1:{port}"], **kw)  # type: ignore[arg-type]
    return ZenohConfig(mode="client", connect=[f"tls/127.0.0.1:{port}"], tls=tls(certs, name), **kw)  # type: ignore[arg-type]


def secure_session(port: int, certs: Path, name: str) -> zenoh.Session:
    return zenoh.open(zenoh_config(client_cfg(port, certs, name)))


def service_sets(port: int, certs: Path) -> list[str]:
    """--set overrides that put a service on mTLS with its own identity."""
    t = tls(certs)
    return [
        f"zenoh.connect=['tls/127.0.0.1:{port}']",
        f"zenoh.tls={{ca: '{t.ca}', cert: '{t.cert}', key: '{t.key}'}}",
    ]
