"""The policy server's store of streamed policy inputs (``PolicyFrame``), and filling a request's named frames.

Per client and input the store keeps the frames of the last ``keep_s`` of frame time (and at most
``max_frames``), by seq. A frame is checked against the backend's ``obs_spec`` on arrival (an input the policy
does not take or a wrong shape: rejected and counted, never stored). JPEG frames are stored as received and
decoded when a request uses them, on the inference thread (one that does not decode to the policy's shape fails
that request with an error reply). ``take`` picks a request's frames (under the server's lock), ``fill``
(inference thread) puts them into the window.

Raw frames are copied on arrival (off the request path) into per-input blocks of ``BLOCK`` consecutive rows, in
arrival order, and a block's last ``steps - 1`` rows are carried into the next block when it starts; so the
frames of a window (consecutive, or evenly spaced, arrivals) are rows of one block, and ``fill`` hands the
backend a read-only view of them instead of stacking (copying) the window on the request path. Rows are never
written again once filled (a new block is allocated instead), so a view stays valid for as long as it is held,
however long an inference takes. Any other window (frames out of order, a JPEG input) is stacked as before.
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


BLOCK = 8  # rows per block of raw frames (a block lives while a stored frame or a backend's view uses it)


class Held:
    """A stored frame (never changed once made): the frame as received (its ``data`` dropped for a raw frame,
    which lives in ``block[row]``), or a JPEG frame with ``block`` None."""

    __slots__ = ("block", "frame", "row")

    def __init__(self, frame: PolicyFrame, block: np.ndarray | None, row: int) -> None:
        self.frame = frame
        self.block = block
        self.row = row

    @property
    def t_ns(self) -> int:
        return self.frame.t_ns

    def pixels(self, shape: tuple[int, ...]) -> np.ndarray:
        return _pixels(self.frame, shape) if self.block is None else self.block[self.row]


class _Blocks:
    """Where one input's raw frames are copied to: the current block and its next free row."""

    __slots__ = ("block", "carry", "n")

    def __init__(self, carry: int) -> None:
        self.block: np.ndarray | None = None
        self.n = 0
        self.carry = carry


class FrameStore:
    def __init__(
        self,
        obs_spec: dict[str, tuple[int, ...]],
        keep_s: float = 1.0,
        max_frames: int = 64,
        max_clients: int = 8,
        steps: int = 2,
    ) -> None:
        self.spec = {k: tuple(v) for k, v in obs_spec.items() if "/" in k}
        self.keep_ns = int(keep_s * 1e9)
        self.max_frames = max_frames
        self.max_clients = max_clients
        self.carry = max(0, min(steps - 1, BLOCK // 2))  # rows carried into a new block (a window spans both)
        self._frames: dict[tuple[str, str], OrderedDict[int, Held]] = {}
        self._blocks: dict[tuple[str, str], _Blocks] = {}

    def _store(self, key: tuple[str, str], f: PolicyFrame, q: OrderedDict[int, Held]) -> Held:
        """Copy a raw frame into its input's current block (a new block when it is full or the frame's dtype or
        shape differs, with the newest ``carry`` frames copied to its first rows)."""
        if f.encoding == "jpeg":
            return Held(f, None, -1)
        b = self._blocks.get(key)
        if b is None:
            b = self._blocks[key] = _Blocks(self.carry)
        data = f.data
        blk = b.block
        if blk is None or b.n >= BLOCK or blk.dtype != data.dtype or blk.shape[1:] != data.shape:
            new = np.empty((BLOCK, *data.shape), data.dtype)
            n = 0
            if blk is not None and blk.dtype == data.dtype and blk.shape[1:] == data.shape:
                # the newest frames of the old block, if still stored and at its end: re-pointed to the new block
                # (new Held objects: one a request already took keeps its old, equal, row)
                tail = [(s, h) for s, h in list(q.items())[-b.carry :] if h.block is blk] if b.carry else []
                if tail and [h.row for _, h in tail] == list(range(b.n - len(tail), b.n)):
                    new[: len(tail)] = blk[b.n - len(tail) : b.n]
                    for i, (s, h) in enumerate(tail):
                        q[s] = Held(h.frame, new, i)
                    n = len(tail)
            b.block, b.n, blk = new, n, new
        blk[b.n] = data
        h = Held(f.model_copy(update={"data": _EMPTY[data.dtype.char]}), blk, b.n)
        b.n += 1
        return h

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
        key = (f.client_id, f.input)
        q = self._frames.setdefault(key, OrderedDict())
        q.pop(f.seq, None)  # a repeated seq is stored again, as the newest
        q[f.seq] = self._store(key, f, q)
        newest = max(x.t_ns for x in q.values())
        while q and (len(q) > self.max_frames or next(iter(q.values())).t_ns < newest - self.keep_ns):
            q.popitem(last=False)
        return None

    def clear(self, client: str | None = None) -> None:
        for k in [k for k in self._frames if client is None or k[0] == client]:
            del self._frames[k]
            self._blocks.pop(k, None)

    def missing(self, obs: ObservationWindow) -> list[Missing]:
        """Every named frame of ``obs`` that is not here (empty: the request can be filled)."""
        out = []
        for name, seqs in obs.frame_refs.items():
            q = self._frames.get((obs.client_id, name), OrderedDict())
            lost = [int(s) for s in seqs if int(s) not in q]
            if lost:
                out.append(Missing(name, lost, sorted(q)))
        return out

    def take(self, obs: ObservationWindow) -> dict[str, list[Held]]:
        """The frames ``obs`` names, per input in step order (call once ``missing`` came back empty)."""
        return {
            name: [self._frames[(obs.client_id, name)][int(s)] for s in seqs] for name, seqs in obs.frame_refs.items()
        }

    def fill(self, obs: ObservationWindow, frames: dict[str, list[Held]]) -> ObservationWindow:
        """``obs`` with ``frames`` (from ``take``) inline: what the backend sees (read-only arrays, as a decoded
        inline window's). Raises ``ValueError`` if a frame cannot be decoded to the policy's shape."""
        if not obs.frame_refs:
            return obs
        rgb, pms = dict(obs.rgb), dict(obs.pointmaps)
        for name, hs in frames.items():
            kind, _, cam = name.partition("/")
            (rgb if kind == "rgb" else pms)[cam] = _window(hs, self.spec[name])
        return obs.model_copy(update={"rgb": rgb, "pointmaps": pms, "frame_refs": {}})


def _window(hs: list[Held], shape: tuple[int, ...]) -> np.ndarray:
    """The (T, ...) array of a window's frames: a view of their block when they are evenly spaced rows of one
    block, else a stack (copy)."""
    blk = hs[0].block
    if blk is not None and all(h.block is blk for h in hs):
        r0 = hs[0].row
        step = hs[1].row - r0 if len(hs) > 1 else 1
        if step > 0 and all(h.row == r0 + i * step for i, h in enumerate(hs)):
            v = blk[r0 : r0 + step * (len(hs) - 1) + 1 : step]
            v.flags.writeable = False
            return v
    out = np.stack([h.pixels(shape) for h in hs])
    out.flags.writeable = False
    return out


_EMPTY = {"B": np.zeros((0,), np.uint8), "f": np.zeros((0,), np.float32)}


def _pixels(f: PolicyFrame, shape: tuple[int, ...]) -> np.ndarray:
    if f.encoding != "jpeg":
        return f.data
    img = cv2.imdecode(np.ascontiguousarray(f.data), cv2.IMREAD_COLOR)
    if img is None or img.shape != shape:
        got = None if img is None else img.shape
        raise ValueError(f"{f.input} seq {f.seq}: JPEG does not decode to the policy's {shape} (got {got})")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
