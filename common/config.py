"""Typed service configuration: YAML file, then environment overrides, then ``--set`` overrides.

A deployment file holds a ``common:`` section plus one section per service (``sim:``, ``wbc:``, ...). A service
reads ``common`` deep-merged with its own section; a file with no section for the service is taken whole.

Environment overrides (values parsed as YAML): ``HOMMI__a__b=v`` applies to every service,
``HOMMI_<SERVICE>__a__b=v`` (service name upper-case) only to that one and wins.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from common.errors import ConfigError
from common.keys import check_id

C = TypeVar("C", bound="ServiceConfig")


class TlsConfig(BaseModel):
    """mTLS for every zenoh link of this process (``deploy.certs`` makes the files, ``make certs``).

    ``{service}`` in ``cert``/``key`` becomes the process's service name, so one ``common`` section gives each
    service its own identity (the certificate's CN is the subject of the router's ACL, ``deploy.acl``).
    """

    model_config = ConfigDict(extra="forbid")

    ca: str = Field(description="PEM file of the CA that signs every peer (root_ca_certificate)")
    cert: str = Field(description="PEM certificate of this process, e.g. certs/{service}.pem")
    key: str = Field(description="PEM private key of this process, e.g. certs/{service}.key")
    verify_name: bool = Field(default=True, description="check the router certificate's names against the endpoint")
    close_link_on_expiration: bool = Field(
        default=False, description="drop a link when its peer's certificate expires (else only new links fail)"
    )

    def for_service(self, service: str | None) -> TlsConfig:
        if service is None and ("{service}" in self.cert or "{service}" in self.key):
            raise ConfigError(f"tls.cert/tls.key name {{service}} ({self.cert!r}) but no service name was given")
        s = service or ""
        return self.model_copy(update={"cert": self.cert.format(service=s), "key": self.key.format(service=s)})


class ZenohConfig(BaseModel):
    """How this process joins the zenoh network."""

    model_config = ConfigDict(extra="forbid")

    mode: Literal["peer", "client", "router"] = "client"
    connect: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    shared_memory: bool = True
    lease_ms: int = Field(default=10_000, ge=500, description="link lease: a silent dead peer is detected after this")
    open_retry_s: float = Field(
        default=15.0, ge=0, description="keep retrying to open the session (router not up yet) for this long"
    )
    tls: TlsConfig | None = Field(default=None, description="mTLS (endpoints must then be tls/...); None: plain tcp")
    extra: dict[str, Any] = Field(default_factory=dict, description="raw zenoh config keys (JSON5 paths -> values)")


class ServiceConfig(BaseModel):
    """Fields every service has. Service configs subclass this."""

    model_config = ConfigDict(extra="forbid")

    robot_id: str = "rby1"
    log_level: Literal["debug", "info", "warning", "error"] = "info"
    clock: Literal["wall", "lockstep"] = "wall"
    lockstep_timeout_s: float = Field(default=10.0, gt=0, description="max wait for a lockstep tick or its inputs")
    lockstep_startup_timeout_s: float = Field(
        default=180.0,
        gt=0,
        description="max wait for the first lockstep tick (participants) and for every participant's ack of it "
        "(the clock master): services may still be loading models",
    )
    zenoh: ZenohConfig = Field(default_factory=ZenohConfig)
    test_clock_offset_ms: float = Field(
        default=0.0,
        description="TESTS ONLY: this process's wall clock reads this much ahead (a host whose clock is off)",
    )

    @field_validator("robot_id")
    @classmethod
    def _robot_id(cls, v: str) -> str:
        check_id(v, "robot_id")
        return v


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _set_path(d: dict[str, Any], path: list[str], value: Any) -> None:
    for p in path[:-1]:
        nxt = d.get(p)
        if not isinstance(nxt, dict):
            nxt = {}
            d[p] = nxt
        d = nxt
    d[path[-1]] = value


def _parse_value(text: str, where: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{where}: cannot parse value {text!r} as YAML: {e}") from e


def read_yaml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as e:
        raise ConfigError(f"config file {str(p)!r} is not valid YAML: {e}") from e
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(p)!r} must hold a mapping at top level")
    return data


def section_for(data: dict[str, Any], service: str) -> dict[str, Any]:
    """``common`` merged with the service's own section (or the whole file if it has neither)."""
    if service in data or "common" in data:
        own = data.get(service) or {}
        common = data.get("common") or {}
        if not isinstance(own, dict) or not isinstance(common, dict):
            raise ConfigError(f"sections 'common' and {service!r} must be mappings")
        return deep_merge(common, own)
    return data


def load_config(
    cls: type[C],
    service: str,
    path: str | Path | None = None,
    overrides: list[str] | None = None,
    env: dict[str, str] | None = None,
) -> C:
    """Build ``cls`` from file, environment and ``key.path=value`` overrides; errors name the field."""
    data: dict[str, Any] = section_for(read_yaml(path), service) if path else {}
    env = dict(os.environ) if env is None else env
    svc_prefix = f"HOMMI_{service.upper()}__"
    for prefix in ("HOMMI__", svc_prefix):
        for k in sorted(env):
            if k.startswith(prefix):
                _set_path(data, k[len(prefix) :].lower().split("__"), _parse_value(env[k], k))
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key.path=value")
        k, v = item.split("=", 1)
        _set_path(data, k.strip().split("."), _parse_value(v, k))
    try:
        return cls.model_validate(data)
    except ValidationError as e:
        lines = [f"{'.'.join(str(x) for x in err['loc'])}: {err['msg']}" for err in e.errors()]
        raise ConfigError(f"invalid {service} config: " + "; ".join(lines)) from e
