"""Make the router's silent refusals visible: access-control denials and rejected TLS handshakes.

zenoh never tells a client that the ACL dropped its message; the router logs it, but only at TRACE
(``zenoh::net::routing::interceptor::access_control``), next to a line for every *allowed* message, and TLS
rejections as WARN lines of ``zenoh_link_tls``. zenoh-python writes its Rust log to file descriptor 1. The
router process (``deploy.router``) points fd 1 at a pipe, reads it on a thread, and hands every line to
``ZenohLogAudit.feed``, which keeps counters (served on ``health/router``) and writes one structured log line
per denial (the first ``LOG_FIRST`` of each kind, then every ``LOG_EVERY``-th), so a denial is never silent and
a flood never floods the log.

What the lines look like (eclipse-zenoh 1.10):
- a decision on a cached key: ``Using cached result: <zid> is unauthorized to Put (ingress) on <key>``;
- a decision computed now: ``<zid> on Interface(lo)+CertCommonName(wbc)+Transport(Tls)+<zid> is unauthorized to
  ...``. The same form is printed for each of the 9 message kinds when the router fills its permission cache for a
  key (after ``ACL (ingress|egress): caching permissions for `<key>` ...`` on the same thread): those lines are
  not decisions and are skipped;
- a peer whose certificate CN matches no subject: ``<zid> did not match any configured ACL subject``; its
  messages are then denied without any log line (default deny), so only its connection is counted.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

log = logging.getLogger("hommi.router.audit")

LOG_FIRST = 5
LOG_EVERY = 1000
CACHE_FILL_LINES = 9  # message kinds per cache entry (access_control.rs `Cache`)

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_THREAD = re.compile(r"ThreadId\((\d+)\)")
_CACHING = re.compile(r"ACL \((ingress|egress)\): caching permissions")
_CACHED = re.compile(r"Using cached result: ([0-9a-f]+) is (un)?authorized to (.+?) \((ingress|egress)\) on (\S+)")
_ACTION = re.compile(r"([0-9a-f]+) on (\S+) is (un)?authorized to (.+?) \((ingress|egress)\) on (\S+)")
_CN = re.compile(r"CertCommonName\(([^)]*)\)")
_UNKNOWN = re.compile(r"([0-9a-f]+) did not match any configured ACL subject")
_TLS_WARN = re.compile(r"WARN.*zenoh_link_tls\S*: (.*)")


def _short(message: str) -> str:
    """'Declare/Undeclare Subscriber' -> 'declare_subscriber', 'Put' -> 'put'."""
    m = message.lower().replace("declare/undeclare ", "declare_").replace(" ", "_")
    return m.replace("declare_liveliness_token", "liveliness_token")


@dataclass
class ZenohLogAudit:
    """Counters of denials and TLS rejections, fed one zenoh log line at a time (any thread)."""

    prefix: str = ""  # key prefix stripped in counter names (hommi/@v1/<robot>/)
    on_other: Callable[[str], None] | None = None  # lines that are neither audit nor trace noise
    denied: int = 0
    tls_rejected: int = 0
    unknown_subjects: int = 0
    by_kind: dict[str, int] = field(default_factory=dict)
    subjects: dict[str, str] = field(default_factory=dict)  # zid -> certificate CN
    _skip: dict[str, int] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def counters(self) -> dict[str, int]:
        with self._lock:
            out = {
                "acl_denied": self.denied,
                "tls_rejected": self.tls_rejected,
                "acl_unknown_subjects": self.unknown_subjects,
            }
            out |= {f"denied {k}": v for k, v in self.by_kind.items()}
            return out

    def feed(self, raw: str) -> None:
        line = _ANSI.sub("", raw).rstrip()
        if not line:
            return
        th = _THREAD.search(line)
        thread = th.group(1) if th else ""
        if _CACHING.search(line):
            self._skip[thread] = CACHE_FILL_LINES
            return
        m = _CACHED.search(line)
        if m:
            if m.group(2):
                self._denial(m.group(1), m.group(3), m.group(4), m.group(5))
            return
        m = _ACTION.search(line)
        if m:
            cn = _CN.search(m.group(2))
            if cn:
                self.subjects[m.group(1)] = cn.group(1)
            if self._skip.get(thread, 0) > 0:
                self._skip[thread] -= 1  # a cache-fill line, not a decision
                return
            if m.group(3):
                self._denial(m.group(1), m.group(4), m.group(5), m.group(6))
            return
        m = _UNKNOWN.search(line)
        if m:
            with self._lock:
                self.unknown_subjects += 1
            log.warning(
                "peer certificate matches no ACL subject: every message of it is denied",
                extra={"zid": m.group(1)},
            )
            return
        m = _TLS_WARN.search(line)
        if m:
            with self._lock:
                self.tls_rejected += 1
                n = self.tls_rejected
            if n <= LOG_FIRST or n % LOG_EVERY == 0:
                log.warning("TLS handshake rejected", extra={"reason": m.group(1)[:200], "count": n})
            return
        if " TRACE " in line or " DEBUG " in line:
            return
        if self.on_other is not None:
            self.on_other(line)

    def _denial(self, zid: str, message: str, flow: str, key: str) -> None:
        subject = self.subjects.get(zid, zid[:8])
        short_key = key[len(self.prefix) :] if self.prefix and key.startswith(self.prefix) else key
        kind = f"{subject} {_short(message)} {flow} {short_key}"
        with self._lock:
            self.denied += 1
            n = self.by_kind.get(kind, 0) + 1
            self.by_kind[kind] = n
        if n <= LOG_FIRST or n % LOG_EVERY == 0:
            log.warning(
                "access denied",
                extra={"subject": subject, "msg_kind": _short(message), "flow": flow, "key": key, "count": n},
            )
