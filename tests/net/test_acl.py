"""The ACL builder: zenoh accepts what it builds, deploy/zenohd.json5 is exactly its output, and the roles say
what the issue asks (checked on the generated rules, not on the role table)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zenoh

from common.keys import ROOT
from deploy.acl import ROLES, build_acl, zenohd_text

REPO = Path(__file__).resolve().parents[2]
P = f"{ROOT}/rby1"


def _allowed(acl: dict, subject: str, message: str, flow: str, key: str) -> bool:
    """Does ``subject`` have a rule allowing ``message`` on ``flow`` whose key expressions include ``key``?
    (Keys are compared literally or by a trailing /** or /* wildcard: enough for our rule set.)"""
    rules = {r["id"]: r for r in acl["rules"]}
    pol = next(p for p in acl["policies"] if subject in p["subjects"])
    for rid in pol["rules"]:
        r = rules[rid]
        if message in r["messages"] and flow in r["flows"]:
            for k in r["key_exprs"]:
                if (
                    k == key
                    or (k.endswith("/**") and key.startswith(k[:-2]))
                    or (k.endswith("/*") and key.startswith(k[:-1]) and "/" not in key[len(k) - 1 :])
                ):
                    return True
    return False


def test_zenohd_json5_is_the_generated_config() -> None:
    assert (REPO / "deploy" / "zenohd.json5").read_text() == zenohd_text(), (
        "deploy/zenohd.json5 is stale: python -m deploy.acl --zenohd > deploy/zenohd.json5"
    )
    cfg = zenoh.Config.from_file(str(REPO / "deploy" / "zenohd.json5"))
    parsed, built = json.loads(cfg.get_json("access_control")), build_acl("rby1")
    for k in ("enabled", "default_permission", "policies"):
        assert parsed[k] == built[k], k
    assert [(r["id"], sorted(r["messages"]), r["flows"], r["key_exprs"]) for r in parsed["rules"]] == [
        (r["id"], sorted(r["messages"]), r["flows"], r["key_exprs"]) for r in built["rules"]
    ]
    assert {s["id"]: s["cert_common_names"] for s in parsed["subjects"]} == {
        s["id"]: s["cert_common_names"] for s in built["subjects"]
    }
    assert json.loads(cfg.get_json("transport/link/protocols")) == ["tls"]


def test_zenoh_accepts_the_acl_and_rejects_a_broken_one() -> None:
    c = zenoh.Config()
    c.insert_json5("access_control", json.dumps(build_acl("rby1")))
    broken = build_acl("rby1")
    broken["rules"][0]["messages"] = ["publish"]  # not a zenoh message name: must fail closed
    with pytest.raises(zenoh.ZError):
        zenoh.Config().insert_json5("access_control", json.dumps(broken))


@pytest.mark.parametrize(
    ("subject", "message", "flow", "key", "allowed"),
    [
        ("wbc", "put", "ingress", f"{P}/robot/command", True),
        ("exec_bridge", "put", "ingress", f"{P}/robot/command", False),
        ("policy_server", "put", "ingress", f"{P}/robot/command", False),
        ("sim", "put", "ingress", f"{P}/robot/command", False),
        ("sim", "put", "ingress", f"{P}/state/robot", True),
        ("cameras", "put", "ingress", f"{P}/sensors/camera/head/rgb", True),
        ("cameras", "put", "ingress", f"{P}/state/robot", False),
        ("rby1", "put", "ingress", f"{P}/state/robot", True),
        ("rby1", "put", "ingress", f"{P}/sensors/camera/head/rgb", False),
        ("rby1", "declare_subscriber", "ingress", f"{P}/robot/command", True),
        ("wbc", "put", "ingress", f"{P}/state/robot", False),
        ("policy_server", "put", "ingress", f"{P}/state/robot", False),
        ("policy_server", "declare_subscriber", "ingress", f"{P}/sensors/camera/head/rgb", False),
        ("policy_server", "declare_subscriber", "ingress", f"{P}/policy/obs/*", True),
        ("policy_server", "put", "ingress", f"{P}/policy/actions/bridge", True),
        ("policy_server", "declare_queryable", "ingress", f"{P}/policy/meta", True),
        ("policy_server", "declare_queryable", "ingress", f"{P}/health/policy_server", True),
        ("policy_server", "declare_queryable", "ingress", f"{P}/health/wbc", False),
        ("policy_server", "put", "ingress", f"{P}/bridge/target", False),
        ("policy_server", "put", "ingress", f"{P}/policy/obs/bridge", False),
        ("exec_bridge", "put", "ingress", f"{P}/bridge/target", True),
        ("exec_bridge", "put", "ingress", f"{P}/policy/obs/bridge", True),
        ("exec_bridge", "put", "ingress", f"{P}/policy/obs/other", False),
        ("exec_bridge", "put", "ingress", f"{P}/policy/actions/bridge", False),
        ("monitor", "declare_subscriber", "ingress", f"{P}/sensors/camera/head/rgb", False),
        ("monitor", "put", "ingress", f"{P}/robot/command", False),
        ("recorder", "declare_subscriber", "ingress", f"{P}/sensors/camera/head/rgb", True),
        ("recorder", "put", "ingress", f"{P}/robot/command", False),
    ],
)
def test_rights_per_role(subject: str, message: str, flow: str, key: str, allowed: bool) -> None:
    assert _allowed(build_acl("rby1"), subject, message, flow, key) is allowed


def test_only_the_named_roles_may_put_commands_state_and_frames() -> None:
    acl = build_acl("rby1")
    puts = {
        f"{P}/robot/command": {"wbc"},
        f"{P}/state/robot": {"sim", "rby1"},
        f"{P}/sensors/camera/head/rgb": {"sim", "cameras"},
        f"{P}/bridge/target": {"exec_bridge"},
        f"{P}/policy/actions/bridge": {"policy_server"},
    }
    for key, who in puts.items():
        assert {r for r in ROLES if _allowed(acl, r, "put", "ingress", key)} == who, key


def test_only_the_operator_may_query_the_reset_and_serve_it_only_the_driver() -> None:
    acl = build_acl("rby1")
    key = f"{P}/reset/rby1"
    assert {r for r in ROLES if _allowed(acl, r, "query", "ingress", key)} == {"operator"}
    assert {r for r in ROLES if _allowed(acl, r, "declare_queryable", "ingress", key)} == {"rby1"}
    for message, k in (
        ("put", f"{P}/robot/command"),
        ("declare_subscriber", f"{P}/sensors/camera/head/rgb"),
        ("query", f"{P}/policy/meta"),
        ("liveliness_token", f"{P}/live/operator"),
    ):
        assert not _allowed(acl, "operator", message, "ingress", k), (message, k)
    assert _allowed(acl, "operator", "query", "ingress", f"{P}/health/rby1")


def test_every_role_has_a_certificate_by_default() -> None:
    from deploy.certs import DEFAULT_NAMES, ROUTER_NAME

    assert set(DEFAULT_NAMES) == {ROUTER_NAME, *ROLES}
