"""The replayer standing in for the policy server, so a live exec_bridge accepts recorded chunks.

It does what the server does on the wire: declares ``live/<policy_service>`` once it can answer, answers
``policy/meta`` with the metadata stored in the recording (``ready=True``), and answers every live
ObservationWindow on ``policy/obs/<client>`` with the recorded chunk of the same anchor time (recorded time =
live anchor - ``offset_ns``, 0 in lockstep), re-stamped with the live request id, client id and anchor. Several
recorded chunks with one anchor are handed out in recorded order; none -> an ``error`` reply naming the anchor
(the bridge counts ``replies_error`` and holds), counted here as ``missing``. In lockstep the live bridge asks for
exactly the recorded anchors; a timed replay's bridge may anchor on other frames and then gets error replies.
"""

from __future__ import annotations

import contextlib
import logging
from collections import defaultdict, deque
from typing import Any

import numpy as np
import zenoh

from common import codec
from common.action_layout import ACTION_DIM
from common.keys import Stream
from common.schemas import ActionChunk, ObservationWindow, PolicyMeta
from common.service import ENCODING, Outbox, Runtime

log = logging.getLogger("hommi.replay")


class ChunkBook:
    """Recorded chunks by anchor time, handed out in recorded order (client id preferred)."""

    def __init__(self, chunks: list[ActionChunk]) -> None:
        self._by_anchor: dict[int, deque[ActionChunk]] = defaultdict(deque)
        self._last: dict[int, ActionChunk] = {}
        for c in chunks:
            self._by_anchor[c.anchor_ns].append(c)
        self.size = len(chunks)

    def take(self, anchor_ns: int, client_id: str) -> ActionChunk | None:
        q = self._by_anchor.get(anchor_ns)
        if q:
            pick = next((c for c in q if c.client_id == client_id), q[0])
            q.remove(pick)
            self._last[anchor_ns] = pick
            return pick
        return self._last.get(anchor_ns)  # asked again for the same anchor: the same answer


class PolicyStandIn:
    def __init__(self, rt: Runtime, meta: PolicyMeta, book: ChunkBook, service: str, offset_ns: int = 0) -> None:
        self.rt = rt
        self.meta = meta.model_copy(update={"ready": True})
        self.book = book
        self.service = service
        self.offset_ns = offset_ns
        self.requests = 0
        self.answered = 0
        self.missing = 0
        self.missing_anchors: list[int] = []
        self._outs: dict[str, Outbox[ActionChunk]] = {}
        self._meta_payload = codec.encode(self.meta)
        self._queryable: Any = None
        self._token: Any = None

    def start(self) -> None:
        k = self.rt.keys
        self._queryable = self.rt.session.declare_queryable(k.policy_meta, self._on_meta)
        self.rt.subscribe(
            "policy_obs",
            k.policy_obs_any,
            ObservationWindow,
            Stream.POLICY_OBS,
            on_message=self.on_obs,
            seq_of=lambda o: o.request_id,
        )
        self._token = self.rt.session.liveliness().declare_token(k.live(self.service))
        log.info("standing in for the policy server", extra={"model_id": self.meta.model_id, "chunks": self.book.size})

    def _on_meta(self, query: zenoh.Query) -> None:
        try:
            query.reply(query.key_expr, self._meta_payload, encoding=ENCODING)
        finally:
            query.drop()

    def _out(self, client: str) -> Outbox[ActionChunk]:
        out = self._outs.get(client)
        if out is None:
            key = self.rt.keys.policy_actions(client)
            out = self.rt.publisher(f"actions_{client}", key, ActionChunk, Stream.POLICY_ACTIONS)
            self._outs[client] = out
        return out

    def reply_for(self, obs: ObservationWindow) -> ActionChunk:
        """The recorded chunk for ``obs``, re-stamped (or an error reply)."""
        rec = self.book.take(obs.anchor_ns - self.offset_ns, obs.client_id)
        if rec is None:
            self.missing += 1
            if len(self.missing_anchors) < 20:
                self.missing_anchors.append(obs.anchor_ns)
            return ActionChunk(
                client_id=obs.client_id,
                request_id=obs.request_id,
                anchor_ns=obs.anchor_ns,
                model_id=self.meta.model_id,
                dt_ns=self.meta.dt_ns,
                actions=np.zeros((0, ACTION_DIM)),
                status="error",
                error=f"replay: the recording has no chunk with anchor_ns={obs.anchor_ns - self.offset_ns}",
            )
        self.answered += 1
        return rec.model_copy(
            update={"client_id": obs.client_id, "request_id": obs.request_id, "anchor_ns": obs.anchor_ns}
        )

    def on_obs(self, obs: ObservationWindow) -> None:
        self.requests += 1
        self._out(obs.client_id).put(self.reply_for(obs))

    def close(self) -> None:
        for h in (self._token, self._queryable):
            if h is not None:
                with contextlib.suppress(Exception):
                    h.undeclare()
        self._token = self._queryable = None

    def summary(self) -> dict[str, Any]:
        return {
            "model_id": self.meta.model_id,
            "requests": self.requests,
            "answered": self.answered,
            "missing": self.missing,
            "missing_anchors": self.missing_anchors,
        }
