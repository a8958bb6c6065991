"""Decode one chunk of steps of an episode: every camera's frames at the plan's per-step frame indices, letterboxed
like the authors (``video.letterbox_geometry``; resize in the decoder), and the head pointmaps from depth. Runs in
the ingest's worker processes; returns plain arrays the writer appends."""

from __future__ import annotations

import numpy as np

from hommi.data.ingest.head_geometry import intrinsics, pointmap_square
from hommi.data.ingest.human import StreamPlan
from hommi.data.iphone import video


def render_chunk(
    streams: list[StreamPlan], a: int, b: int, pointmap_res: int, threads: int
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(rgb {camera: (b-a, S, S, 3) uint8}, pointmaps {'head': (b-a, P, P, 3) float16}) for steps ``a..b-1``."""
    rgb: dict[str, np.ndarray] = {}
    pms: dict[str, np.ndarray] = {}
    for s in streams:
        idx = s.frame_for_step[a:b]
        cw, ch, left, top = video.letterbox_geometry(s.video.width, s.video.height, s.res)
        out = np.zeros((b - a, s.res, s.res, 3), dtype=np.uint8)
        first, last = int(idx.min()), int(idx.max())
        frames: dict[int, np.ndarray] = {}
        need = set(idx.tolist())
        for i, img in video.decode_range(s.video, first, last, size=(cw, ch), threads=threads):
            if i in need:
                frames[i] = img
        for k, i in enumerate(idx):
            out[k, top : top + ch, left : left + cw] = frames[int(i)]
        rgb[s.camera] = out
        if (
            s.depth_path is not None
            and s.depth_hw is not None
            and s.depth_for_step is not None
            and s.K_depth is not None
        ):
            h, w = s.depth_hw
            depth = np.memmap(s.depth_path, dtype="<f2", mode="r").reshape(-1, h, w)
            K = intrinsics(s.K_depth, w, h)
            di = s.depth_for_step[a:b]
            cache: dict[int, np.ndarray] = {}
            pm = np.empty((b - a, pointmap_res, pointmap_res, 3), dtype=np.float16)
            for k, di_k in enumerate(di):
                j = int(di_k)
                if j not in cache:
                    cache = {j: pointmap_square(np.asarray(depth[j]), K, pointmap_res)}
                pm[k] = cache[j]
            pms["head"] = pm
            del depth
    return rgb, pms


__all__ = ["render_chunk"]
