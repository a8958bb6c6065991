"""The robot router's access control: who may publish, subscribe, query and declare liveliness on which key.

Subjects are mTLS certificate common names (``deploy.certs``: CN = service name). Deny by default; every right
is one ``Grant`` below, and ``build_acl`` expands grants into zenoh ``access_control`` rules, because zenoh needs
more than the obvious message per right (measured with eclipse-zenoh 1.10, ``tests/net/test_acl_live.py``):

- publish K: ``put`` (and ``delete``) ingress on K, plus ``declare_subscriber`` egress, else the publisher never
  learns of a matching subscriber and drops its own puts. Subscriber declarations are passed to everyone
  (``EVERYONE``: they only name keys), since the declared key (``policy/obs/*``) need not lie inside the
  publisher's key (``policy/obs/bridge``). So a denied publisher still sees ``matching`` True: the denial is
  at the router (counted and logged by ``deploy.zenoh_audit``).
- subscribe K: ``declare_subscriber`` ingress and ``put``/``delete`` egress on K.
- serve K (queryable): ``declare_queryable`` and ``reply`` ingress on K, ``query`` egress. A query's key may
  be wider than the queryable's (``health/*`` reaching ``health/wbc``) and egress is checked against the query's
  key, so queries are passed to everyone (``EVERYONE``); only a subject with a ``query`` right sends one, and an
  answer still needs ``reply`` on the queryable's own key.
- query K: ``query`` ingress, ``reply`` egress (without it ``get`` returns no reply and no error).
- token K: ``liveliness_token`` ingress. watch K: ``declare_liveliness_subscriber`` and ``liveliness_query``
  ingress, ``liveliness_token`` egress.

Roles (``ROLES``, one per service name): the wbc alone puts robot commands; the sim or the drivers (``rby1``: state,
``cameras``: frames) alone put state and camera frames;
the policy server reads observation windows and puts action chunks and its meta/health, nothing else (no
cameras, no commands); the exec_bridge puts targets and observation windows (and reads the sim's privileged
``sim/objects`` for the scripted expert); only ``eval`` may reset the sim; ``viz`` only reads. ``monitor``
(the launcher, ops tools) reads state, targets, chunks, health and liveliness; ``recorder`` reads everything;
``operator`` (a person's certificate, ``python -m services.drivers.rby1.reset``) may only query ``reset/*``
(the driver's explicit reset after a fault) and ``health/*``: no other identity can reset the robot. A subject
with no role (a certificate with another CN) matches no rule and gets the default: deny.

    python -m deploy.acl --robot rby1            # the access_control section as JSON
    python -m deploy.acl --zenohd > deploy/zenohd.json5   # the production zenohd config that embeds it
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from typing import Any, Literal

from common.keys import ROOT, check_id

Action = Literal["publish", "subscribe", "serve", "query", "token", "watch"]

#: what each kind of right needs, as (flow, messages)
EXPANSION: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "publish": (("ingress", ("put", "delete")),),
    "subscribe": (("ingress", ("declare_subscriber",)), ("egress", ("put", "delete"))),
    "serve": (("ingress", ("declare_queryable", "reply")),),
    "query": (("ingress", ("query",)), ("egress", ("reply",))),
    "token": (("ingress", ("liveliness_token",)),),
    "watch": (("ingress", ("declare_liveliness_subscriber", "liveliness_query")), ("egress", ("liveliness_token",))),
}


@dataclass(frozen=True)
class Grant:
    action: Action
    keys: tuple[str, ...]  # relative to hommi/@v1/<robot>/


def _service(name: str) -> tuple[Grant, ...]:
    """What every service does for itself: its liveliness token and its health queryable."""
    return (Grant("token", (f"live/{name}",)), Grant("serve", (f"health/{name}",)))


def _lockstep(name: str) -> tuple[Grant, ...]:
    return (Grant("subscribe", ("clock",)), Grant("publish", (f"clock/ack/{name}",)))


ROBOT_OUT = ("state/robot", "sensors/camera/**")
ROLES: dict[str, tuple[Grant, ...]] = {
    "sim": (
        *_service("sim"),
        Grant("publish", (*ROBOT_OUT, "sim/scene", "sim/objects", "clock")),
        Grant("subscribe", ("robot/command", "clock/ack/*", "sim/reset")),
    ),
    # the real robot: services.drivers.rby1 (state, commands; its reset queryable) and services.drivers.cameras
    "rby1": (
        *_service("rby1"),
        Grant("publish", ("state/robot",)),
        Grant("subscribe", ("robot/command",)),
        Grant("serve", ("reset/rby1",)),
    ),
    "cameras": (
        *_service("cameras"),
        Grant("publish", ("sensors/camera/**",)),
        Grant("subscribe", ("state/robot",)),
    ),
    "wbc": (
        *_service("wbc"),
        *_lockstep("wbc"),
        Grant("publish", ("robot/command",)),
        Grant("subscribe", ("state/robot", "bridge/target")),
    ),
    "exec_bridge": (
        *_service("exec_bridge"),
        *_lockstep("exec_bridge"),
        Grant("publish", ("bridge/target", "policy/obs/{client}")),
        Grant("subscribe", ("sensors/camera/**", "state/robot", "policy/actions/{client}", "sim/objects")),
        Grant("query", ("policy/meta",)),
        # the policy server's token, and its own role's: a second bridge refuses to start
        Grant("watch", ("live/policy_server", "live/exec_bridge")),
    ),
    "policy_server": (
        *_service("policy_server"),
        Grant("subscribe", ("policy/obs/*",)),
        Grant("publish", ("policy/actions/*",)),
        Grant("serve", ("policy/meta",)),
    ),
    # the closed-loop evaluation (simulation only): a lockstep participant that resets the sim per episode
    "eval": (
        *_lockstep("eval"),
        Grant("publish", ("sim/reset",)),
        Grant("subscribe", ("sim/objects", "state/robot", "bridge/target")),
        Grant("watch", ("live/*",)),
    ),
    # the live viewer: reads, never writes
    "viz": (
        *_service("viz"),
        Grant("subscribe", ("state/robot", "sensors/camera/**", "bridge/target", "policy/actions/*", "sim/scene")),
    ),
    "monitor": (
        Grant("subscribe", ("state/robot", "bridge/target", "policy/actions/*", "sim/scene", "sim/objects")),
        Grant("query", ("health/*", "policy/meta")),
        Grant("watch", ("live/*",)),
    ),
    "operator": (Grant("query", ("reset/*", "health/*")),),
    "recorder": (
        *_service("recorder"),
        Grant("subscribe", ("**",)),
        Grant("query", ("health/*", "policy/meta")),
        Grant("watch", ("live/*",)),
    ),
}
#: declarations every subject may receive (they carry key names only; publishers need them for matching)
EVERYONE: tuple[tuple[str, tuple[str, ...]], ...] = (("egress", ("declare_subscriber", "declare_queryable", "query")),)


def build_acl(
    robot_id: str, clients: tuple[str, ...] = ("bridge",), roles: tuple[str, ...] | None = None
) -> dict[str, Any]:
    """The zenoh ``access_control`` section for one robot. ``clients`` are the policy client ids a bridge may use
    (``policy/obs/<client>``, ``policy/actions/<client>``)."""
    check_id(robot_id, "robot id")
    for c in clients:
        check_id(c, "client id")
    prefix = f"{ROOT}/{robot_id}"
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    everyone_ids = []
    for i, (flow, messages) in enumerate(EVERYONE):
        rid = f"everyone_{i}"
        rules.append(_rule(rid, flow, messages, [f"{prefix}/**"]))
        everyone_ids.append(rid)
    for role in roles or tuple(ROLES):
        grants = ROLES[role]
        ids = list(everyone_ids)
        for g_i, g in enumerate(grants):
            keys = [f"{prefix}/{k.format(client=c)}" for k in g.keys for c in (clients if "{client}" in k else ("",))]
            keys = list(dict.fromkeys(keys))
            for f_i, (flow, messages) in enumerate(EXPANSION[g.action]):
                rid = f"{role}_{g.action}_{g_i}_{f_i}"
                rules.append(_rule(rid, flow, messages, keys))
                ids.append(rid)
        subjects.append({"id": role, "cert_common_names": [role]})
        policies.append({"id": role, "rules": ids, "subjects": [role]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _rule(rid: str, flow: str, messages: tuple[str, ...], keys: list[str]) -> dict[str, Any]:
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": list(messages), "key_exprs": keys}


ZENOHD_HEADER = """\
// Production router on the robot workstation: `zenohd -c deploy/zenohd.json5` (run from the repository root, so
// the certs/ paths resolve; `make certs ROUTER_HOST=<robot IP>` creates them).
// GENERATED by `python -m deploy.acl --zenohd > deploy/zenohd.json5` from deploy/acl.py: edit that, not this
// (tests/net/test_acl.py fails when they differ). mTLS only (transport.link.protocols), deny-by-default ACL whose
// subjects are certificate common names. Denials are logged at TRACE only: run with
// RUST_LOG=warn,zenoh::net::routing::interceptor::access_control=trace and keep the "unauthorized" lines, or use
// `python -m deploy.router --config deploy/robot.yaml`, which counts and logs them (health/router).
"""


def zenohd_config(robot_id: str = "rby1", clients: tuple[str, ...] = ("bridge",)) -> dict[str, Any]:
    """The whole zenohd configuration of the robot workstation (what deploy/zenohd.json5 holds)."""
    return {
        "mode": "router",
        "listen": {"endpoints": ["tls/0.0.0.0:7447"]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "transport": {
            "link": {
                "protocols": ["tls"],
                "tx": {"lease": 1000, "keep_alive": 4},
                "tls": {
                    "root_ca_certificate": "certs/ca.pem",
                    "listen_certificate": "certs/router.pem",
                    "listen_private_key": "certs/router.key",
                    "enable_mtls": True,
                    "close_link_on_expiration": False,
                },
            }
        },
        "access_control": build_acl(robot_id, clients),
    }


def zenohd_text(robot_id: str = "rby1", clients: tuple[str, ...] = ("bridge",)) -> str:
    return ZENOHD_HEADER + json.dumps(zenohd_config(robot_id, clients), indent=2) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m deploy.acl", description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="rby1")
    ap.add_argument("--client", action="append", default=[], help="policy client ids (default: bridge)")
    ap.add_argument("--zenohd", action="store_true", help="print the whole zenohd config (deploy/zenohd.json5)")
    args = ap.parse_args(argv)
    clients = tuple(args.client) or ("bridge",)
    if args.zenohd:
        print(zenohd_text(args.robot, clients), end="")
    else:
        print(json.dumps(build_acl(args.robot, clients), indent=2))


if __name__ == "__main__":
    main()
