"""Compact storage (recording.compact): smaller files, and the reader gives back the received bytes exactly."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from common import codec
from common.pointmap import depth_to_pointmap
from common.schemas import CameraFrame, Intrinsics, Message, ObservationWindow, PolicyFrame
from recording import compact
from recording.compact import REF_FRAMES, CompactError, d4_decode, d4_encode
from recording.reader import RecordingError, RecordingReader
from tests.replay.synth import KEYS, write

pytestmark = pytest.mark.replay
MS = 1_000_000
H = W = 48
K = Intrinsics(width=W, height=H, fx=40.0, fy=40.0, cx=(W - 1) / 2, cy=(H - 1) / 2)
POSE = np.array([0.1, 0.0, 1.2, 1.0, 0.0, 0.0, 0.0])


def frame(cam: str, enc: str, seq: int, data: np.ndarray) -> CameraFrame:
    h, w = data.shape[:2]
    k = K if (h, w) == (H, W) else Intrinsics(width=w, height=h, fx=40.0, fy=40.0, cx=w / 2, cy=h / 2)
    t = 10**9 + seq * 50 * MS
    return CameraFrame(
        camera_id=cam,
        seq=seq,
        capture_ns=t,
        receive_ns=t + 40 * MS,
        encoding=enc,  # type: ignore[arg-type]
        intrinsics=k,
        T_base_camera=POSE,
        data=data,
    )


def depth(seq: int, rng: np.random.Generator) -> np.ndarray:
    d = (1.0 + np.add.outer(np.arange(H), np.arange(W)) * 0.01 + 0.001 * seq).astype(np.float32)
    d[rng.random((H, W)) < 0.2] = 0.0  # holes: no measurement
    return d


def window(request_id: int, rgb: dict[str, np.ndarray], pm: np.ndarray) -> ObservationWindow:
    t = 10**9 + request_id * 100 * MS
    poses = np.tile(POSE, (2, 1))
    return ObservationWindow(
        client_id="bridge",
        request_id=request_id,
        anchor_ns=t,
        deadline_ns=t + 10**9,
        dt_ns=50 * MS,
        timestamps_ns=np.array([t - 50 * MS, t]),
        rgb=rgb,
        pointmaps={"head": pm},
        T_odom_camera={c: poses for c in rgb} | {"head": poses},
        capture_ns={c: np.array([t - 50 * MS, t]) for c in rgb},
        ee_left=poses,
        ee_right=poses,
        gripper_widths=np.full((2, 2), 0.05),
        base_pose=poses,
        head_pose=poses,
    )


def pipeline_items(n: int = 30) -> list[tuple[str, Message, int]]:
    """What a sim run records: head rgb + depth + pointmap (its back-projection), a wrist rgb, and windows that
    carry the head frames as they are, the wrist frames area-resized, and one step that matches nothing."""
    rng = np.random.default_rng(0)
    items: list[tuple[str, Message, int]] = []
    rgb_head: list[np.ndarray] = []
    rgb_wrist: list[np.ndarray] = []
    log = 5 * 10**9
    for seq in range(n):
        log += 50 * MS
        img = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        wimg = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
        d = depth(seq, rng)
        rgb_head.append(img)
        rgb_wrist.append(wimg)
        items += [
            (KEYS.camera("head", "rgb"), frame("head", "rgb8", seq, img), log),
            (KEYS.camera("head", "depth"), frame("head", "depth32f", seq, d), log),
            (KEYS.camera("head", "pointmap"), frame("head", "xyz32f", seq, depth_to_pointmap(d, K)), log),
            (KEYS.camera("wrist_left", "rgb"), frame("wrist_left", "rgb8", seq, wimg), log),
        ]
        if seq >= 1 and seq % 2 == 1:
            heads = np.stack(rgb_head[-2:])
            wrists = np.stack([cv2.resize(w, (32, 32), interpolation=cv2.INTER_AREA) for w in rgb_wrist[-2:]])
            if seq == 5:
                wrists[0, 0, 0, 0] ^= 1  # a step that is no recorded frame: stays inline
            pm = rng.random((2, 4, 4, 3), dtype=np.float32)
            items.append((KEYS.policy_obs("bridge"), window(seq, {"head": heads, "wrist_left": wrists}, pm), log + 1))
    return items


def test_streamed_policy_frames_are_stored_as_references(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    items: list[tuple[str, Message, int]] = []
    for seq in range(4):
        img = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        items.append((KEYS.camera("head", "rgb"), frame("head", "rgb8", seq, img), seq))
        for name, data in (
            ("rgb/head", img),
            ("rgb/head_small", cv2.resize(img, (16, 16), interpolation=cv2.INTER_AREA)),
        ):
            pf = PolicyFrame(client_id="bridge", input="rgb/head", seq=seq, t_ns=seq, encoding="rgb8", data=data)
            items.append((KEYS.policy_frames("bridge", name), pf, seq))
    path = write(tmp_path / "pf.mcap", items)
    msgs = RecordingReader(path).scan()
    assert [m.data for m in msgs] == [codec.encode(m) for _, m, _ in items]
    assert all(m.stored_bytes < 600 for m in msgs if m.schema == "PolicyFrame")


def test_d4_is_lossless_for_every_bit_pattern() -> None:
    rng = np.random.default_rng(1)
    words = rng.integers(0, 2**32, (37, 53), dtype=np.uint64).astype(np.uint32)
    f = words.view(np.float32)
    f[0, :4] = [np.nan, -0.0, np.inf, -np.inf]
    assert np.array_equal(d4_decode(d4_encode(f), 37, 53), f.view(np.uint32))
    with pytest.raises(CompactError, match="cannot hold"):
        d4_decode(b"\0" * 10, 2, 2)


def test_compact_file_reads_back_byte_identical_and_is_smaller(tmp_path: Path) -> None:
    items = pipeline_items()
    raw = write(tmp_path / "raw.mcap", items, compact=False, compression="none")
    small = write(tmp_path / "small.mcap", items, compact=True, compression="none")
    r = RecordingReader(small)
    msgs = r.scan()
    assert [m.data for m in msgs] == [codec.encode(m) for _, m, _ in items]
    assert [m.size for m in msgs] == [len(m.data) for m in msgs]
    assert [m.topic for m in msgs] == [k for k, _, _ in items]
    by_topic = {}
    for m in msgs:
        by_topic.setdefault(m.topic, []).append(m)
    # depth delta-coded (same size before chunk compression), pointmap as a reference to that depth, windows
    # reduced to their proprioception and the one step that matches no frame
    assert all(m.stored_bytes < m.size // 50 for m in by_topic[KEYS.camera("head", "pointmap")])
    win = by_topic[KEYS.policy_obs("bridge")]
    assert all(m.stored_bytes < 40_000 for m in win) and max(m.stored_bytes for m in win) > 3072 > min(
        m.stored_bytes for m in win
    )
    compact_channels = {c.topic for c in r.channels.values() if c.compact}
    assert compact_channels == {
        KEYS.camera("head", "depth"),
        KEYS.camera("head", "pointmap"),
        KEYS.policy_obs("bridge"),
    }
    assert small.stat().st_size < 0.55 * raw.stat().st_size
    # and with chunk compression the delta-coded depth shrinks too
    z = write(tmp_path / "z.mcap", items, compact=True, compression="zstd")
    zraw = write(tmp_path / "zraw.mcap", items, compact=False, compression="zstd")
    assert z.stat().st_size < 0.7 * zraw.stat().st_size  # random pixels: only depth + windows shrink
    assert [m.data for m in RecordingReader(z).messages()] == [m.data for m in msgs]


def test_what_the_writer_did_is_counted(tmp_path: Path) -> None:
    from recording.writer import Received, RecordingWriter

    w = RecordingWriter(tmp_path / "s.mcap")
    for key, msg, log in pipeline_items():
        w.add(Received(key, codec.encode(msg), log, "application/msgpack"))
    w.close()
    st = w.compact_stats
    assert st["depth_d4"] == 30 and st["pointmap_pmz_ref"] == 30 and st["pointmap_pmz"] == 0
    assert st["input_inline"] == 1 and st["input_refs"] == 15 * 4 - 1
    assert w.stored_bytes < w.payload_bytes


def test_pointmap_that_is_no_back_projection_is_delta_coded_whole(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    pm = rng.random((H, W, 3), dtype=np.float32)
    d = depth(0, rng)
    pz = depth_to_pointmap(d, K)
    items: list[tuple[str, Message, int]] = [
        (KEYS.camera("head", "pointmap"), frame("head", "xyz32f", 0, pm), 1),
        (KEYS.camera("head", "pointmap"), frame("head", "xyz32f", 1, pz), 2),  # no depth frame: its own z plane
    ]
    path = write(tmp_path / "p.mcap", items)
    msgs = RecordingReader(path).scan()
    assert [m.data for m in msgs] == [codec.encode(m) for _, m, _ in items]
    assert msgs[1].stored_bytes < msgs[1].size // 2 < msgs[0].stored_bytes


def test_windows_reference_only_frames_the_reader_still_keeps(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    imgs = [rng.integers(0, 256, (H, W, 3), dtype=np.uint8) for _ in range(REF_FRAMES + 4)]
    items: list[tuple[str, Message, int]] = [
        (KEYS.camera("head", "rgb"), frame("head", "rgb8", i, im), i) for i, im in enumerate(imgs)
    ]
    pm = np.zeros((2, 4, 4, 3), np.float32)
    # the oldest frame is out of reach (stored inline), the newest two are referenced
    items.append((KEYS.policy_obs("bridge"), window(1, {"head": np.stack([imgs[0], imgs[-1]])}, pm), 99))
    path = write(tmp_path / "w.mcap", items)
    msgs = RecordingReader(path).scan()
    assert msgs[-1].data == codec.encode(items[-1][1])
    assert H * W * 3 < msgs[-1].stored_bytes < 2 * H * W * 3


def test_a_file_cut_short_restores_every_whole_chunk(tmp_path: Path) -> None:
    items = pipeline_items(20)
    full = write(tmp_path / "f.mcap", items, chunk_bytes=64 * 1024)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size * 2 // 3])
    r = RecordingReader(cut)
    got = [m.data for m in r.messages()]
    assert r.truncated and 0 < len(got) < len(items)
    assert got == [codec.encode(m) for _, m, _ in items[: len(got)]]


def test_restore_refuses_to_give_other_bytes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(tmp_path / "c.mcap", pipeline_items(4))
    real = cv2.resize
    monkeypatch.setattr(compact.cv2, "resize", lambda *a, **k: real(*a, **k) // 2)  # "another OpenCV"
    with pytest.raises(CompactError, match="other pixels"):
        [m.data for m in RecordingReader(path).messages()]


def test_unknown_storage_format_is_a_clear_error(tmp_path: Path) -> None:
    from mcap.writer import Writer

    p = tmp_path / "future.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("t", compact.MESSAGE_ENCODING, 0, {"storage": "compact/9"})
        w.add_message(cid, log_time=0, data=b"x", publish_time=0)
        w.finish()
    with pytest.raises(RecordingError, match="compact/9"):
        RecordingReader(p).scan()


def test_stored_messages_are_exactly_msgpack_of_their_recipe() -> None:
    """``_pack`` writes skeleton and d4 planes straight into one buffer: the bytes are msgpack.packb of the list
    it stands for (the format the reader parses), for holes in any order, with and without d4 blocks."""
    import msgpack

    rng = np.random.default_rng(3)
    d = depth(1, rng)
    payload = codec.encode(frame("head", "depth32f", 1, d))
    span = next(s for s in codec.array_spans(payload)[1] if s.path == ("data",))
    other = codec.ArraySpan(("x",), np.dtype("u1"), (5,), 7, 5)  # a small hole before the big one
    stats = compact.CompactStats()
    block = compact._D4(d, np.full(d.shape, 7, np.uint32))  # a dirty scratch buffer must not matter
    got = compact._pack(payload, [(span, ["d4", H, W, block]), (other, ["ref", "t", 3, "id", 0, 0, 0])], stats)
    skeleton = payload[:7] + payload[12 : span.offset] + payload[span.offset + span.nbytes :]
    want = msgpack.packb(
        [
            compact.FORMAT,
            len(payload),
            skeleton,
            [[7, 5, "ref", "t", 3, "id", 0, 0, 0], [span.offset, span.nbytes, "d4", H, W, d4_encode(d)]],
        ],
        use_bin_type=True,
    )
    assert bytes(got) == want and stats.saved_bytes == span.nbytes + 5
    assert (
        d4_encode(d)
        == np.ascontiguousarray(
            np.diff(d.view(np.uint32), axis=1, prepend=np.uint32(0)).view(np.uint8).reshape(-1, 4).T
        ).tobytes()
    )


def test_d4_planes_are_right_where_opencv_does_not_split_into_them(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(4)
    f = rng.integers(0, 2**32, (9, 11), dtype=np.uint64).astype(np.uint32).view(np.float32)
    want = d4_encode(f)
    monkeypatch.setattr(compact.cv2, "split", lambda src, mv: [np.zeros_like(p) for p in mv])  # new arrays
    assert d4_encode(f) == want
