"""Test helpers: an episode as a 20 Hz camera over 60 Hz steps, streamed with the dataset's frame index."""

from __future__ import annotations

import numpy as np

from hommi.data.episode import Episode, Steps
from hommi.data.store import EpisodeAppender

FRAME_KEYS = ("rgb/wrist_left", "rgb/wrist_right", "rgb/head", "pointmap/head")


def held_frames(ep: Episode, every: int = 3) -> tuple[Episode, np.ndarray]:
    """``ep`` as a 20 Hz camera over 60 Hz steps: frame ``k // every`` shown at step ``k`` (and the index)."""
    s = ep.steps
    shown = np.arange(len(s)) // every
    held = Steps(
        timestamps_ns=s.timestamps_ns, T_left=s.T_left, T_right=s.T_right, T_head_camera=s.T_head_camera,
        widths=s.widths, look_at=s.look_at, T_head=s.T_head,
        rgb={c: v[::every][shown] for c, v in s.rgb.items()},
        pointmaps={c: v[::every][shown] for c, v in s.pointmaps.items()},
    )  # fmt: skip
    return Episode(meta=ep.meta, steps=held), shown


def append_indexed(app: EpisodeAppender, ep: Episode, shown: np.ndarray, chunk: int, every: int = 3) -> None:
    """Stream ``ep`` (frames per step, repeating) in chunks holding only their new frames + the frame index."""
    s, stored = ep.steps, 0
    for a in range(0, len(s), chunk):
        b = min(len(s), a + chunk)
        new = range(stored, int(shown[a:b].max()) + 1)
        app.append(
            Steps(
                timestamps_ns=s.timestamps_ns[a:b], T_left=s.T_left[a:b], T_right=s.T_right[a:b],
                T_head_camera=s.T_head_camera[a:b], widths=s.widths[a:b], look_at=s.look_at[a:b],
                rgb={c: v[[k * every for k in new]] for c, v in s.rgb.items()},
                pointmaps={c: v[[k * every for k in new]] for c, v in s.pointmaps.items()},
                frame_index=dict.fromkeys(FRAME_KEYS, shown[a:b]),
            )
        )  # fmt: skip
        stored = new.stop
