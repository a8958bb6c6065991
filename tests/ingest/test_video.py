"""Reopening a probed video for a frame range (``video.decoded_range``, ``REOPEN_OPTIONS``: no probing decode,
the probed reorder depth set on the decoder) gives exactly the frames of a plain open and full decode, with and
without B-frames (reordering), from the start and after a seek."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from hommi.data.iphone import video

N = 60


def _write(path: Path, bframes: int) -> None:
    with av.open(str(path), "w", format="mov") as c:
        s = c.add_stream("libx264", rate=Fraction(60, 1))
        s.width, s.height, s.pix_fmt = 96, 64, "yuv420p"
        s.options = {"crf": "30", "preset": "veryfast", "bf": str(bframes), "g": "12", "keyint_min": "12"}
        rng = np.random.default_rng(0)
        base = rng.integers(0, 255, (64, 192, 3), dtype=np.uint8)
        for i in range(N):
            f = av.VideoFrame.from_ndarray(np.ascontiguousarray(base[:, i : i + 96]), format="rgb24")
            f.pts = i
            f.time_base = Fraction(1, 60)
            c.mux(s.encode(f))
        c.mux(s.encode(None))


def _reference(path: Path, info: video.VideoInfo) -> dict[int, np.ndarray]:
    """Every frame by its presentation index: a plain open (FFmpeg's probing decode) and a full decode."""
    out: dict[int, np.ndarray] = {}
    with av.open(str(path)) as c:
        for f in c.decode(c.streams.video[0]):
            out[int(np.searchsorted(info.pts, f.pts))] = f.to_ndarray(format="rgb24")
    return out


@pytest.mark.parametrize("bframes", [0, 2])
def test_reopened_ranges_decode_the_plain_opens_frames(tmp_path: Path, bframes: int) -> None:
    path = tmp_path / "v.mov"
    _write(path, bframes)
    info = video.probe(path)
    assert info.n_frames == N and info.key_pts.size > 2  # several seek points
    assert (info.reorder_depth > 0) == (bframes > 0)  # the reordering case is the one exercised
    ref = _reference(path, info)
    assert sorted(ref) == list(range(N))
    for first, last in [(0, N - 1), (13, 40), (37, N - 1), (25, 25)]:
        got = [(i, f.to_ndarray(format="rgb24")) for i, f in video.decoded_range(info, first, last, threads=1)]
        assert [i for i, _ in got] == list(range(first, last + 1))
        for i, img in got:
            np.testing.assert_array_equal(img, ref[i])
        resized = list(video.decode_range(info, first, last, size=(48, 32), threads=1))
        assert [i for i, _ in resized] == list(range(first, last + 1))
        # only the wanted frames are converted: the same images as converting every frame
        wanted = np.arange(first, last + 1)[::3]
        some = list(video.decode_range(info, first, last, size=(48, 32), threads=1, wanted=wanted))
        assert [i for i, _ in some] == wanted.tolist()
        for (i, img), (k, ref_img) in zip(some, resized[::3], strict=True):
            assert i == k
            np.testing.assert_array_equal(img, ref_img)
