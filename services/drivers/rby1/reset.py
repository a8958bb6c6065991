"""The explicit reset after an RB-Y1 fault, sent by a person (the ``operator`` identity):

    python -m services.drivers.rby1.reset --config deploy/robot.yaml
    python -m services.drivers.rby1.reset --config deploy/robot.yaml --set "zenoh.connect=['tls/ROBOT_IP:7447']"

After a fault (e-stop, control-manager fault, lost SDK link, state or command stream failure) the driver
forwards no command until it is reset. This queries ``reset/rby1`` (``common.keys``) with the certificate of the
``operator`` identity (``certs/operator.pem``: ``{service}`` in ``common.zenoh.tls`` becomes ``operator``); the
router's ACL (``deploy.acl``) lets only that identity query it, so neither a service nor the GPU box can reset the
robot. The driver answers with its health after the attempt; one JSON line is printed.

Exit status: 0 the driver is out of fault (``ready`` or ``holding``: it holds the measured pose until commands
arrive); 1 the reset was refused (the cause persists, e.g. the e-stop is still pressed: the reply's errors say
why) or the driver answered with an error; 2 a bad config or no session; 3 no reply (the driver is not running,
or this certificate is not the operator's: a denied query is dropped at the router, which logs it).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass

import zenoh

from common import codec
from common.config import ServiceConfig, load_config
from common.errors import HommiError
from common.keys import Keys
from common.schemas import Health
from common.service import zenoh_config

IDENTITY = "operator"
DRIVER = "rby1"
#: How many of the driver's latest errors the printed line carries.
SHOWN_ERRORS = 5


@dataclass(frozen=True)
class ResetOutcome:
    """What one reset query returned: the driver's health, an error reply, or nothing."""

    health: Health | None = None
    error: str = ""

    @property
    def exit_code(self) -> int:
        if self.health is not None:
            return 0 if self.health.state != "fault" else 1
        return 1 if self.error else 3

    def summary(self, service: str) -> dict[str, object]:
        if self.health is None:
            why = self.error or (
                f"no reply from {service}: is the driver running, and is this the operator's certificate? "
                "(the router drops a denied query and logs it)"
            )
            return {"service": service, "reset": False, "error": why}
        h = self.health
        return {
            "service": service,
            "reset": h.state != "fault",
            "state": h.state,
            "resets": h.counters.get("resets", 0),
            "errors": list(h.errors[-SHOWN_ERRORS:]),
        }


def send_reset(session: zenoh.Session, keys: Keys, service: str = DRIVER, timeout_s: float = 10.0) -> ResetOutcome:
    """Query ``reset/<service>`` once and wait up to ``timeout_s`` for the driver's answer (blocking)."""
    for reply in session.get(keys.reset(service), timeout=timeout_s):
        if reply.ok is not None:
            return ResetOutcome(codec.decode(reply.ok.payload.to_bytes(), Health))
        if reply.err is not None:
            return ResetOutcome(error=reply.err.payload.to_string())
    return ResetOutcome()


def main(argv: list[str] | None = None) -> int:
    doc = __doc__ or ""
    ap = argparse.ArgumentParser(prog="python -m services.drivers.rby1.reset", description=doc.split("\n\n")[0])
    ap.add_argument("--config", help="deployment file (its common section: robot id, zenoh, tls)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    ap.add_argument("--service", default=DRIVER, help="the driver to reset (its reset/<service> queryable)")
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the driver's answer")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(ServiceConfig, IDENTITY, args.config, args.set)
        session = zenoh.open(zenoh_config(cfg.zenoh, IDENTITY))
    except (HommiError, zenoh.ZError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        outcome = send_reset(session, Keys(cfg.robot_id), args.service, args.timeout)
    finally:
        session.close()
    print(json.dumps(outcome.summary(args.service)))
    return outcome.exit_code


if __name__ == "__main__":
    sys.exit(main())
