"""The policy server's store of streamed policy inputs (``PolicyFrame``), and filling a request's named frames.

Per client and input the store keeps the frames of the last ``keep_s`` of frame time (and at most
``max_frames``), by seq. A frame is checked against the backend's ``obs_spec`` on arrival (an input the policy
does not take or a wrong shape: rejected and counted, never stored). JPEG frames are stored as received and
decoded when a request uses them, on the inference thread (one that does not decode to the policy's shape fails
that request with an error reply). ``take`` (event loop) picks a request's frames, ``fill`` (inference thread)
puts them into the window, so the store is never read while it changes.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import cv2
import numpy as np

from common.schemas import ObservationWindow, PolicyFrame


@dataclass(frozen=True)
class Missing:
    """What a request named that the store does not hold (for the ``missing_frames`` reply)."""

    name: str
    seqs: list[int]
    held: list[int]

    def text(self) -> str:
        have = f"{self.held[0]}..{self.held[-1]}" if self.held else "none"
        return f"{self.name} seq {self.seqs} never arrived (the server holds {have})"


class FrameStore:
    def __init__(
        self, obs_spec: dict[str, tuple[int, ...]], keep_s: float = 1.0, max_frames: int = 64, max_clients: int = 8
    ) -> None:
        self.spec = {k: tuple(v) for k, v in obs_spec.items() if "/" in k}
        self.keep_ns = int(keep_s * 1e9)
        self.max_frames = max_frames
        self.max_clients = max_clients
        self._frames: dict[tuple[str, str], OrderedDict[int, PolicyFrame]] = {}

    def check(self, f: PolicyFrame) -> str | None:
        """Why ``f`` cannot be stored, or None."""
        shape = self.spec.get(f.input)
        if shape is None:
            return f"input {f.input!r} is not one the policy takes ({sorted(self.spec)})"
        if f.encoding != "jpeg" and tuple(f.data.shape) != shape:
            return f"{f.input}: shape {f.data.shape} is not the policy's {shape}"
        clients = {c for c, _ in self._frames}
        if f.client_id not in clients and len(clients) >= self.max_clients:
            return f"client {f.client_id!r}: the store already holds frames of {self.max_clients} clients"
        return None

    def add(self, f: PolicyFrame) -> str | None:
        """Store ``f``; the reason it was rejected, or None."""
        err = self.check(f)
        if err is not None:
            return err
        q = self._frames.setdefault((f.client_id, f.input), OrderedDict())
        q[f.seq] = f
        q.move_to_end(f.seq)
        newest = max(x.t_ns for x in q.values())
        while q and (len(q) > self.max_frames or next(iter(q.values())).t_ns < newest - self.keep_ns):
            q.popitem(last=False)
        return None

    def clear(self, client: str | None = None) -> None:
        for k in [k for k in self._frames if client is None or k[0] == client]:
            del self._frames[k]

    def missing(self, obs: ObservationWindow) -> list[Missing]:
        """Every named frame of ``obs`` that is not here (empty: the request can be filled)."""
        out = []
        for name, seqs in obs.frame_refs.items():
            q = self._frames.get((obs.client_id, name), OrderedDict())
            lost = [int(s) for s in seqs if int(s) not in q]
            if lost:
                out.append(Missing(name, lost, sorted(q)))
        return out

    def take(self, obs: ObservationWindow) -> dict[str, list[PolicyFrame]]:
        """The frames ``obs`` names, per input in step order (call once ``missing`` came back empty)."""
        return {
            name: [self._frames[(obs.client_id, name)][int(s)] for s in seqs] for name, seqs in obs.frame_refs.items()
        }

    def fill(self, obs: ObservationWindow, frames: dict[str, list[PolicyFrame]]) -> ObservationWindow:
        """``obs`` with ``frames`` (from ``take``) inline: what the backend sees. Raises ``ValueError`` if a frame
        cannot be decoded to the policy's shape."""
        if not obs.frame_refs:
            return obs
        rgb, pms = dict(obs.rgb), dict(obs.pointmaps)
        for name, fs in frames.items():
            kind, _, cam = name.partition("/")
            (rgb if kind == "rgb" else pms)[cam] = np.stack([_pixels(f, self.spec[name]) for f in fs])
        return obs.model_copy(update={"rgb": rgb, "pointmaps": pms, "frame_refs": {}})


def _pixels(f: PolicyFrame, shape: tuple[int, ...]) -> np.ndarray:
    if f.encoding != "jpeg":
        return f.data
    img = cv2.imdecode(np.ascontiguousarray(f.data), cv2.IMREAD_COLOR)
    if img is None or img.shape != shape:
        got = None if img is None else img.shape
        raise ValueError(f"{f.input} seq {f.seq}: JPEG does not decode to the policy's {shape} (got {got})")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
