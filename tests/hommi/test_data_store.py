"""The dataset format: round trips (directory and zip), the authors' layout, atomic writes, bad datasets."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import zipfile
from pathlib import Path

import numcodecs
import numpy as np
import pytest
import zarr
from imagecodecs.numcodecs import Jpegxl

from hommi.data.conventions import head_from_camera, robot_tcp_to_umi, umi_tcp_to_robot
from hommi.data.episode import DatasetError, Episode, EpisodeMeta, Steps
from hommi.data.frame_codec import POINTMAP_CODEC, EncodedFrames, FrameCodecError, ImageCodec, encode_frames
from hommi.data.layouts import pose_from_pos_rotvec
from hommi.data.sampler import SamplerConfig
from hommi.data.samples import TrainingSet
from hommi.data.store import Dataset, DatasetWriter, read_json_attrs
from hommi.data.synthetic import synthetic_episode
from tests.hommi.held_frames import FRAME_KEYS, append_indexed, held_frames

SMALL = {"wrist_size": 32, "head_size": 32}


def small(seed: int, n: int = 12, **kw: object) -> Episode:
    return synthetic_episode(n, seed=seed, **SMALL, **kw)  # type: ignore[arg-type]


def write(path: Path, episodes: list[Episode], **kw: object) -> None:
    with DatasetWriter(path, step_rate_hz=60.0, **kw) as w:  # type: ignore[arg-type]
        for ep in episodes:
            w.add_episode(ep)


@pytest.mark.parametrize("name", ["d.zarr", "d.zarr.zip"])
def test_round_trip_keeps_poses_exactly_and_images_within_jpeg_error(tmp_path: Path, name: str) -> None:
    eps = [small(0), small(1, 9)]
    write(tmp_path / name, eps)
    write(tmp_path / name, [small(2, 7)])  # append to an existing dataset
    ds = Dataset(tmp_path / name)
    assert ds.n_episodes == 3 and len(ds) == 12 + 9 + 7 and ds.step_rate_hz == 60.0
    assert [e.meta.name for e in ds.episodes] == ["synthetic_00000", "synthetic_00001", "synthetic_00002"]
    assert ds.episodes[0].meta.code_version  # filled by the writer
    back = ds.episode(1)
    ref = eps[1].steps
    for key in ("T_left", "T_right", "T_head_camera", "widths", "look_at"):
        np.testing.assert_allclose(getattr(back.steps, key), getattr(ref, key), atol=1e-12, err_msg=key)
    np.testing.assert_array_equal(back.steps.timestamps_ns, ref.timestamps_ns)
    for cam in ("wrist_left", "wrist_right", "head"):
        err = np.abs(back.steps.rgb[cam].astype(int) - ref.rgb[cam].astype(int))
        assert err.mean() < 2.0 and err.max() < 40, cam  # JPEG q95 on smooth content
    np.testing.assert_array_equal(back.steps.pointmaps["head"], ref.pointmaps["head"].astype(np.float32))
    assert back.meta == eps[1].meta.model_copy(update={"code_version": back.meta.code_version})


def test_streamed_episode_equals_added_episode(tmp_path: Path) -> None:
    ep = small(3, 10)
    with DatasetWriter(tmp_path / "s.zarr", step_rate_hz=60.0) as w, w.open_episode(ep.meta) as app:
        s = ep.steps
        for lo, hi in ((0, 4), (4, 10)):
            app.append(
                type(s)(
                    timestamps_ns=s.timestamps_ns[lo:hi],
                    T_left=s.T_left[lo:hi],
                    T_right=s.T_right[lo:hi],
                    T_head_camera=s.T_head_camera[lo:hi],
                    widths=s.widths[lo:hi],
                    look_at=s.look_at[lo:hi],  # type: ignore[index]
                    rgb={k: v[lo:hi] for k, v in s.rgb.items()},
                    pointmaps={k: v[lo:hi] for k, v in s.pointmaps.items()},
                )
            )
    got = Dataset(tmp_path / "s.zarr").episode(0)
    np.testing.assert_allclose(got.steps.T_left, ep.steps.T_left, atol=1e-12)
    assert len(got) == 10


def test_jpegxl_codec_writes_the_authors_codec(tmp_path: Path) -> None:
    write(tmp_path / "x.zarr", [small(0, 3)], image_codec=ImageCodec("jpegxl", 99))
    arr = zarr.open_group(str(tmp_path / "x.zarr"), mode="r")["data/rgb_wrist_left"]
    assert arr.compressor.codec_id == "imagecodecs_jpegxl"
    assert Dataset(tmp_path / "x.zarr").frame("rgb", "wrist_left", 0).shape == (32, 32, 3)


# --------------------------------------------------------------------------------------------- authors


def _authors_zip(path: Path, eps: list[Episode]) -> None:
    """A replay buffer in the authors' layout (UMI TCP axes, rotation vectors, camera-frame look-at)."""
    from scipy.spatial.transform import Rotation

    def cat(f):  # type: ignore[no-untyped-def]
        return np.concatenate([f(e.steps) for e in eps])

    store = zarr.MemoryStore()
    root = zarr.group(store)
    data, meta = root.require_group("data"), root.require_group("meta")
    for side, key in (("left", "T_left"), ("right", "T_right"), ("head", "T_head_camera")):
        T = cat(lambda s, key=key: getattr(s, key))
        if side != "head":
            T = robot_tcp_to_umi(T, side)
        data.array(f"gripper_{side}_eef_pos", T[:, :3, 3].astype(np.float32), compressor=None)
        rv = Rotation.from_matrix(T[:, :3, :3]).as_rotvec().astype(np.float32)
        data.array(f"gripper_{side}_eef_rot_axis_angle", rv, compressor=None)
    w = cat(lambda s: s.widths).astype(np.float32)
    data.array("gripper_left_gripper_width", w[:, :1], compressor=None)
    data.array("gripper_right_gripper_width", w[:, 1:], compressor=None)
    H = cat(lambda s: s.T_head_camera)
    la = cat(lambda s: s.look_at)
    p_cam = np.einsum("nji,nj->ni", H[:, :3, :3], la - H[:, :3, 3])
    data.array("camera_head_lookatpoint", p_cam.astype(np.float16), chunks=(1, 3), compressor=None)
    jxl = Jpegxl(level=99, lossless=False, numthreads=1)
    for ours, theirs in (("wrist_left", "camera_left_main_rgb"), ("head", "camera_head_main_rgb")):
        img = cat(lambda s, ours=ours: s.rgb[ours])
        data.array(theirs, img, chunks=(1, *img.shape[1:]), compressor=jxl)
    pm = cat(lambda s: s.pointmaps["head"]).astype(np.float16)
    blosc = numcodecs.Blosc(cname="zstd", clevel=5, shuffle=numcodecs.Blosc.BITSHUFFLE)
    data.array("camera_head_pointmap", pm, chunks=(1, *pm.shape[1:]), compressor=blosc)
    meta.array("episode_ends", np.cumsum([len(e) for e in eps]).astype(np.int64), compressor=None)
    zs = zarr.ZipStore(str(path), mode="w")
    zarr.copy_store(store, zs)
    zs.close()


def test_reads_the_authors_replay_buffer(tmp_path: Path) -> None:
    eps = [small(0), small(1, 8)]
    _authors_zip(tmp_path / "dataset.zarr.zip", eps)
    ds = Dataset(tmp_path / "dataset.zarr.zip")
    assert ds.layout.name == "authors" and ds.n_episodes == 2 and ds.step_rate_hz == 60.0
    assert set(ds.cameras) == {"wrist_left", "head"} and ds.pointmap_cameras == ("head",)
    got = ds.episode(1).steps
    ref = eps[1].steps
    np.testing.assert_allclose(got.T_left, ref.T_left, atol=2e-5)  # float32 rotation vectors
    np.testing.assert_allclose(got.T_right, ref.T_right, atol=2e-5)
    np.testing.assert_allclose(got.T_head_camera, ref.T_head_camera, atol=2e-5)
    np.testing.assert_allclose(got.look_at, ref.look_at, atol=5e-3)  # float16 camera-frame points
    assert np.abs(np.diff(got.timestamps_ns) - 1e9 / 60).max() <= 1.0  # their 60 Hz grid, ns rounding
    assert np.abs(got.rgb["head"].astype(int) - ref.rgb["head"]).mean() < 3


def test_tcp_conventions() -> None:
    T = pose_from_pos_rotvec(np.array([[0.1, 0.2, 0.3]]), np.array([[0.3, -0.2, 0.5]]))
    for side in ("left", "right"):
        ours = umi_tcp_to_robot(T, side)
        np.testing.assert_allclose(ours[:, :3, 3], T[:, :3, 3])
        # the approach axis: UMI +z is this robot's -z
        np.testing.assert_allclose(ours[0, :3, :3] @ [0, 0, -1], T[0, :3, :3] @ [0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(robot_tcp_to_umi(ours, side), T, atol=1e-12)
    link = head_from_camera(T)
    np.testing.assert_allclose(link[0, :3, :3] @ [1, 0, 0], T[0, :3, :3] @ [0, 0, 1], atol=1e-12)  # x = optical axis
    np.testing.assert_allclose(link[0, :3, :3] @ [0, 0, 1], T[0, :3, :3] @ [0, -1, 0], atol=1e-12)  # z = image up


# --------------------------------------------------------------------------------------------- atomicity


def _killed_writer(path: str) -> None:
    w = DatasetWriter(path)
    app = w.open_episode(small(9, 12).meta)
    app.append(small(9, 12).steps)
    app.close()
    os.kill(os.getpid(), signal.SIGKILL)  # dies before commit()


@pytest.mark.parametrize("name", ["k.zarr", "k.zarr.zip"])
def test_killed_writer_leaves_the_previous_dataset(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    write(path, [small(0), small(1)])
    proc = mp.get_context("fork").Process(target=_killed_writer, args=(str(path),))
    proc.start()
    proc.join(60)
    assert proc.exitcode == -signal.SIGKILL
    ds = Dataset(path)
    assert ds.n_episodes == 2 and len(ds) == 24
    ds.validate_frames()
    write(path, [small(2)])  # the next writer cleans up and appends
    assert Dataset(path).n_episodes == 3


def test_failed_episode_is_discarded_and_the_rest_commits(tmp_path: Path) -> None:
    path = tmp_path / "f.zarr"
    write(path, [small(0)])
    with DatasetWriter(path) as w:
        w.add_episode(small(1))
        with pytest.raises(RuntimeError), w.open_episode(small(2).meta) as app:
            app.append(small(2).steps)
            raise RuntimeError("source file broke mid-episode")
    ds = Dataset(path)
    assert [e.meta.name for e in ds.episodes] == ["synthetic_00000", "synthetic_00001"] and len(ds) == 24


def test_second_writer_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "l.zarr"
    with DatasetWriter(path, step_rate_hz=60.0), pytest.raises(DatasetError, match="another process"):
        DatasetWriter(path, step_rate_hz=60.0)


def test_writer_refuses_mismatched_episodes(tmp_path: Path) -> None:
    path = tmp_path / "m.zarr"
    write(path, [small(0)])
    with DatasetWriter(path) as w:
        with pytest.raises(DatasetError, match=r"synthetic_00000.*already"):
            w.add_episode(small(0))
        bad = small(5)
        bad.steps.rgb = {k: v for k, v in bad.steps.rgb.items() if k != "head"}
        with pytest.raises(DatasetError, match=r"synthetic_00005.*missing \['rgb_head'\]"):
            w.add_episode(bad)
        with pytest.raises(DatasetError, match=r"synthetic_00006.*timestamps_ns.*20\.000 Hz"):
            w.add_episode(synthetic_episode(6, seed=6, step_rate_hz=20.0, **SMALL))
        with pytest.raises(DatasetError, match=r"synthetic_00007.*rgb_wrist_left.*\[48, 48, 3\]"):
            w.add_episode(synthetic_episode(6, seed=7, wrist_size=48, head_size=32))
    assert Dataset(path).n_episodes == 1


# --------------------------------------------------------------------------------------------- bad datasets


def test_episode_validation_names_episode_and_key() -> None:
    ep = small(0)
    ep.steps.T_left = ep.steps.T_left.copy()
    ep.steps.T_left[5, 0, 3] = np.nan
    with pytest.raises(DatasetError, match=r"'synthetic_00000', key 'T_left'.*step 5"):
        ep.validate()
    ep = small(1)
    ep.steps.widths = ep.steps.widths.astype(np.int64)
    with pytest.raises(DatasetError, match=r"'synthetic_00001', key 'widths': dtype int64"):
        ep.validate()


def _tamper(path: Path, fn) -> None:  # type: ignore[no-untyped-def]
    root = zarr.open_group(str(path), mode="a")
    fn(root)


def _dataset(tmp_path: Path) -> Path:
    path = tmp_path / "b.zarr"
    write(path, [small(0), small(1), small(2)])
    return path


def test_missing_key_is_named(tmp_path: Path) -> None:
    path = _dataset(tmp_path)
    _tamper(path, lambda r: r["data"].__delitem__("tcp_right_pose7"))
    with pytest.raises(DatasetError, match=r"key 'data/tcp_right_pose7': missing"):
        Dataset(path)


def test_wrong_dtype_is_named(tmp_path: Path) -> None:
    path = _dataset(tmp_path)

    def retype(r: zarr.Group) -> None:
        a = r["data/gripper_widths"][:]
        del r["data"]["gripper_widths"]
        r["data"].array("gripper_widths", a.astype(np.int32), compressor=None)

    _tamper(path, retype)
    with pytest.raises(DatasetError, match=r"key 'data/gripper_widths': dtype int32"):
        Dataset(path)


def test_nan_pose_names_the_episode(tmp_path: Path) -> None:
    path = _dataset(tmp_path)

    def poison(r: zarr.Group) -> None:
        a = r["data/head_camera_pose7"]
        row = a[12 + 3]
        row[1] = np.nan
        a[12 + 3] = row

    _tamper(path, poison)
    with pytest.raises(
        DatasetError, match=r"episode 'synthetic_00001', key 'data/head_camera_pose7': NaN or inf at step 3"
    ):
        Dataset(path)


def test_empty_episode_is_named(tmp_path: Path) -> None:
    path = _dataset(tmp_path)

    def empty(r: zarr.Group) -> None:
        attrs = r.attrs.asdict()
        attrs["ranges"][1] = [12, 12]
        r.attrs.put(attrs)

    _tamper(path, empty)
    with pytest.raises(DatasetError, match=r"episode 'synthetic_00001'.*empty"):
        Dataset(path)


def test_truncated_zip_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "t.zarr.zip"
    write(path, [small(0), small(1)])
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match=r"t\.zarr\.zip.*cannot be opened"):
        Dataset(path)


def test_missing_frame_chunk_names_episode_and_step(tmp_path: Path) -> None:
    path = _dataset(tmp_path)
    (path / "data" / "rgb_head" / "26.0.0.0").unlink()
    ds = Dataset(path)
    with pytest.raises(
        DatasetError, match=r"episode 'synthetic_00002', key 'data/rgb_head', step 2: the chunk is missing"
    ):
        ds.frame("rgb", "head", 26)
    with pytest.raises(DatasetError, match="chunk is missing"):
        ds.validate_frames()


def test_damaged_zip_member_is_named(tmp_path: Path) -> None:
    path = tmp_path / "c.zarr.zip"
    write(path, [small(0)])
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("data/rgb_wrist_left/4.0.0.0")
    raw = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    raw[start + 40 : start + 60] = b"\x00" * 20
    path.write_bytes(bytes(raw))
    ds = Dataset(path)
    with pytest.raises(DatasetError, match=r"episode 'synthetic_00000', key 'data/rgb_wrist_left', step 4"):
        ds.frame("rgb", "wrist_left", 4)


def _read_in_child(ds: Dataset, q: mp.Queue) -> None:  # type: ignore[type-arg]
    try:
        q.put(float(sum(ds.frame("rgb", "head", i).mean() for i in range(len(ds)))))
    except Exception as e:  # pragma: no cover - reported to the parent
        q.put(repr(e))


def test_forked_readers_of_one_zip_do_not_share_a_handle(tmp_path: Path) -> None:
    path = tmp_path / "w.zarr.zip"
    write(path, [small(0), small(1)])
    ds = Dataset(path)
    expect = float(sum(ds.frame("rgb", "head", i).mean() for i in range(len(ds))))
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    procs = [ctx.Process(target=_read_in_child, args=(ds, q)) for _ in range(2)]
    for p in procs:
        p.start()
    got = [q.get(timeout=60) for _ in procs]
    for p in procs:
        p.join(30)
    assert got == [expect, expect]


def test_ingest_fingerprint_is_a_field_and_old_datasets_keep_theirs(tmp_path: Path) -> None:
    import json

    fp = "ab" * 32
    ep = small(0)
    ep = Episode(meta=ep.meta.model_copy(update={"ingest_fingerprint": fp}), steps=ep.steps)
    path = tmp_path / "fp.zarr"
    write(path, [ep, small(1)])
    assert [e.meta.ingest_fingerprint for e in Dataset(path).episodes] == [fp, ""]
    attrs_file = path / ".zattrs"
    attrs = json.loads(attrs_file.read_text())
    for m in attrs["episodes"]:  # what the first writers stored: extra["ingest_fingerprint"], no field
        m["extra"]["ingest_fingerprint"] = m.pop("ingest_fingerprint")
    attrs_file.write_text(json.dumps(attrs))
    old = Dataset(path).episodes
    assert [e.meta.ingest_fingerprint for e in old] == [fp, ""]
    assert all("ingest_fingerprint" not in e.meta.extra for e in old)
    with pytest.raises(ValueError, match="differ"):
        EpisodeMeta.model_validate({**ep.meta.model_dump(), "extra": {"ingest_fingerprint": "cd" * 32}})
    with pytest.raises(ValueError, match="ingest_fingerprint"):
        EpisodeMeta(name="x", origin="human", ingest_fingerprint="not a sha256")


# --------------------------------------------------------------------------------------------- frame index


@pytest.mark.parametrize("name", ["i.zarr", "i.zarr.zip"])
def test_frame_index_stores_each_frame_once_and_reads_per_step(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    held, shown = held_frames(small(4, 20))
    with DatasetWriter(path, step_rate_hz=60.0) as w:
        w.add_episode(small(0))
        with w.open_episode(held.meta) as app:
            append_indexed(app, held, shown, chunk=7)  # chunks start mid-frame: steps 7, 14 repeat earlier frames
        w.add_episode(small(1))
    ds = Dataset(path)
    assert [len(e) for e in ds.episodes] == [12, 20, 12] and ds.n_rows == 44
    assert ds.n_frames("rgb", "head") == 12 + 7 + 12 and ds.n_frames("pointmap", "head") == 31
    root = zarr.open_group(zarr.ZipStore(str(path), mode="r") if name.endswith(".zip") else str(path), mode="r")
    assert root["data/rgb_head"].shape[0] == 31 and root["index/rgb_head"].shape == (44,)
    back = ds.episode(1).steps
    ref = held.steps
    np.testing.assert_array_equal(back.pointmaps["head"], ref.pointmaps["head"].astype(np.float32))
    for cam in ("wrist_left", "wrist_right", "head"):
        assert np.abs(back.rgb[cam].astype(int) - ref.rgb[cam].astype(int)).mean() < 2.0
        np.testing.assert_array_equal(back.rgb[cam][0::3], back.rgb[cam][1::3][: len(back.rgb[cam][0::3])])
    np.testing.assert_array_equal(
        ds.episode(2).steps.pointmaps["head"], small(1).steps.pointmaps["head"].astype(np.float32)
    )
    ds.validate_frames()


def test_frame_index_is_checked(tmp_path: Path) -> None:
    held, shown = held_frames(small(4, 9))
    path = tmp_path / "x.zarr"
    with DatasetWriter(path, step_rate_hz=60.0) as w, w.open_episode(held.meta) as app:
        bad = Steps(**{**held.steps.__dict__, "rgb": {c: v[:2] for c, v in held.steps.rgb.items()}})
        bad.frame_index = dict.fromkeys(FRAME_KEYS[:3], shown)  # shows frame 2 of 2
        with pytest.raises(DatasetError, match=r"key 'rgb_\w+': frame index values in \[0, 2\], the episode has 2"):
            app.append(bad)
        with pytest.raises(DatasetError, match=r"key 'rgb/head': has a frame index but no frames"):
            app.append(Steps(**{**held.steps.__dict__, "rgb": {}, "frame_index": {"rgb/head": shown}}))
        append_indexed(app, held, shown, chunk=4)
    with DatasetWriter(path) as w:
        w.add_episode(small(1))

    def point_past_the_frames(r: zarr.Group) -> None:
        idx = r["index/rgb_head"]
        idx[10] = r["data/rgb_head"].shape[0]  # step 1 of the second episode

    _tamper(path, point_past_the_frames)
    with pytest.raises(DatasetError, match=r"episode 'synthetic_00001', key 'index/rgb_head': frame row 15 outside"):
        Dataset(path)


def as_version_1(path: Path) -> None:
    """Rewrite a contiguous directory dataset the way the first writers stored it (format version 1): one frame
    per step, ``n_steps``, ``meta/episode_ends``, no index, no ranges."""
    root = zarr.open_group(str(path), mode="a")
    attrs = root.attrs.asdict()
    for key in attrs["frame_rows"]:  # the stored chunks, copied (not re-encoded) to one per step
        old, idx = root["data"][key], root["index"][key][:]
        raw = [root.store[f"data/{key}/{r}.0.0.0"] for r in idx]
        tail, comp, dtype = old.shape[1:], old.compressor, old.dtype
        del root["data"][key]
        root["data"].create(key, shape=(len(raw), *tail), chunks=(1, *tail), dtype=dtype, compressor=comp)
        for i, b in enumerate(raw):
            root.store[f"data/{key}/{i}.0.0.0"] = b
    del root["index"]
    ends = np.asarray([b for _, b in attrs["ranges"]], dtype=np.int64)
    assert np.array_equal(ends, np.cumsum([b - a for a, b in attrs["ranges"]]))
    root["meta"].array("episode_ends", ends, compressor=None)
    n = attrs.pop("n_rows")
    for k in ("frame_rows", "ranges"):
        del attrs[k]
    root.attrs.put({**attrs, "format_version": 1, "n_steps": n})


def test_version_1_datasets_are_read_and_appended_to(tmp_path: Path) -> None:
    path = tmp_path / "v1.zarr"
    held, shown = held_frames(small(4, 15))
    with DatasetWriter(path, step_rate_hz=60.0) as w:
        w.add_episode(small(0))
        with w.open_episode(held.meta) as app:
            append_indexed(app, held, shown, chunk=4)
    before = [Dataset(path).episode(e).steps for e in range(2)]
    as_version_1(path)
    assert read_json_attrs(path)["format_version"] == 1 and not (path / "index").exists()
    v1 = Dataset(path)
    assert v1.layout.frame_index == {} and v1.n_frames("rgb", "head") == 27
    for e in range(2):
        np.testing.assert_array_equal(v1.episode(e).steps.rgb["head"], before[e].rgb["head"])
    with DatasetWriter(path) as w:  # appending writes version 2 (the identity index for the old rows)
        w.add_episode(small(2))
    attrs = read_json_attrs(path)
    assert attrs["format_version"] == 2 and attrs["ranges"] == [[0, 12], [12, 27], [27, 39]]
    assert "n_steps" not in attrs and not (path / "meta" / "episode_ends").exists()
    v2 = Dataset(path)
    for e in range(2):
        np.testing.assert_array_equal(v2.episode(e).steps.pointmaps["head"], before[e].pointmaps["head"])
        np.testing.assert_array_equal(v2.episode(e).steps.rgb["wrist_left"], before[e].rgb["wrist_left"])
    assert v2.n_frames("rgb", "head") == 39


# --------------------------------------------------------------------------------------------- replace, delete


def _renamed(ep: Episode, name: str) -> Episode:
    return Episode(meta=ep.meta.model_copy(update={"name": name}), steps=ep.steps)


@pytest.mark.parametrize("name", ["r.zarr", "r.zarr.zip"])
def test_replace_keeps_the_position_and_delete_removes(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    write(path, [small(0), small(1), small(2)])
    new = _renamed(small(7, 20), "synthetic_00001")
    with DatasetWriter(path) as w:
        with pytest.raises(DatasetError, match=r"already has an episode of that name \(replace=True"):
            w.add_episode(new)
        with pytest.raises(DatasetError, match="no episode of that name to replace"):
            w.add_episode(small(5), replace=True)
        w.add_episode(new, replace=True)
        assert w.dead_rows == 12
    ds = Dataset(path)
    assert [e.meta.name for e in ds.episodes] == ["synthetic_00000", "synthetic_00001", "synthetic_00002"]
    assert [len(e) for e in ds.episodes] == [12, 20, 12] and ds.n_rows == 56 and ds.dead_rows == 12
    assert ds.episodes[1].start == 36 and ds.episode_of(40).meta.name == "synthetic_00001"
    got = ds.episode(1).steps
    np.testing.assert_array_equal(got.timestamps_ns, new.steps.timestamps_ns)
    np.testing.assert_array_equal(got.pointmaps["head"], new.steps.pointmaps["head"].astype(np.float32))
    np.testing.assert_array_equal(
        ds.episode(2).steps.pointmaps["head"], small(2).steps.pointmaps["head"].astype(np.float32)
    )
    with pytest.raises(DatasetError, match="step row 20 belongs to no episode"):
        ds.episode_of(20)
    ds.validate_frames()
    with DatasetWriter(path) as w:
        w.delete_episode("synthetic_00000")
        with pytest.raises(DatasetError, match="no episode of that name to delete"):
            w.delete_episode("synthetic_00000")
        w.add_episode(small(3))
    ds = Dataset(path)
    assert [e.meta.name for e in ds.episodes] == ["synthetic_00001", "synthetic_00002", "synthetic_00003"]
    assert len(ds) == 44 and ds.dead_rows == 24
    ts = TrainingSet([str(path)], _tiny_model(), SamplerConfig(query_period_s=1 / 60, pad_end=True, val_ratio=0.0))
    for s in (ts.split.train[i] for i in range(len(ts.split.train))):
        ep = ds.episodes[s.episode]
        assert ep.start <= s.obs.min() and s.actions.max() < ep.end  # samples never reach into dead rows


def _tiny_model():  # type: ignore[no-untyped-def]
    from hommi.config import _update, get_config

    return _update(
        get_config("tiny"), model={"wrist": {"image_size": 32}, "head": {"image_size": 32, "num_tokens": 4}}
    ).model


def _killed_replacer(path: str) -> None:
    w = DatasetWriter(path)
    w.delete_episode("synthetic_00000")
    w.add_episode(_renamed(small(8, 30), "synthetic_00001"), replace=True)
    os.kill(os.getpid(), signal.SIGKILL)  # dies before commit()


@pytest.mark.parametrize("name", ["kr.zarr", "kr.zarr.zip"])
def test_killed_replace_leaves_the_previous_dataset(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    write(path, [small(0), small(1)])
    proc = mp.get_context("fork").Process(target=_killed_replacer, args=(str(path),))
    proc.start()
    proc.join(60)
    assert proc.exitcode == -signal.SIGKILL
    ds = Dataset(path)
    assert [(e.meta.name, len(e)) for e in ds.episodes] == [("synthetic_00000", 12), ("synthetic_00001", 12)]
    assert ds.dead_rows == 0
    ds.validate_frames()
    with DatasetWriter(path) as w:  # the next writer cuts the dead writer's rows and goes on
        w.add_episode(_renamed(small(8, 30), "synthetic_00001"), replace=True)
    assert Dataset(path).n_rows == 54 and len(Dataset(path)) == 42


# --------------------------------------------------------------------------------------------- encoded frames


def _encoded(ep: Episode, codec: ImageCodec | None = None) -> Steps:
    s = ep.steps
    c = (codec or ImageCodec()).make()
    return Steps(
        **{
            **s.__dict__,
            "rgb": {k: encode_frames(v, "rgb", c) for k, v in s.rgb.items()},
            "pointmaps": {k: encode_frames(v, "pointmap", POINTMAP_CODEC) for k, v in s.pointmaps.items()},
        }
    )


def test_frames_encoded_by_the_caller_are_stored_as_the_writer_would(tmp_path: Path) -> None:
    ep = small(3, 10)
    write(tmp_path / "a.zarr", [ep])
    with DatasetWriter(tmp_path / "e.zarr", step_rate_hz=60.0) as w, w.open_episode(ep.meta) as app:
        app.append(_encoded(ep))
    for key in ("rgb_head", "rgb_wrist_left", "pointmap_head"):
        for i in range(10):
            a = (tmp_path / "a.zarr" / "data" / key / f"{i}.0.0.0").read_bytes()
            assert a == (tmp_path / "e.zarr" / "data" / key / f"{i}.0.0.0").read_bytes(), (key, i)
    np.testing.assert_array_equal(
        Dataset(tmp_path / "e.zarr").episode(0).steps.rgb["head"],
        Dataset(tmp_path / "a.zarr").episode(0).steps.rgb["head"],
    )


def test_encoded_frames_are_checked(tmp_path: Path) -> None:
    ep = small(3, 6)
    path = tmp_path / "c.zarr"
    with DatasetWriter(path, step_rate_hz=60.0) as w, w.open_episode(ep.meta) as app:
        with pytest.raises(
            DatasetError, match=r"key 'rgb_\w+': frames encoded with \{'id': 'imagecodecs_jpeg', 'level': 80"
        ):
            app.append(_encoded(ep, ImageCodec("jpeg", 80)))
        bad = _encoded(ep)
        head = bad.rgb["head"]
        bad.rgb = {
            **bad.rgb,
            "head": EncodedFrames(head.codec, head.frame_shape, head.dtype, (b"not a jpeg", *head.chunks[1:])),
        }
        with pytest.raises(DatasetError, match=r"key 'rgb_head': cannot decode the chunk"):
            app.append(bad)
        small_head = encode_frames(ep.steps.rgb["head"][:, :16, :16], "rgb", ImageCodec().make())
        bad.rgb = {**bad.rgb, "head": EncodedFrames(head.codec, head.frame_shape, head.dtype, small_head.chunks)}
        with pytest.raises(DatasetError, match=r"key 'rgb_head': decodes to .*768"):
            app.append(bad)
        bad.rgb = {**bad.rgb, "head": head}
        bad.pointmaps = {"head": EncodedFrames(head.codec, (32, 32, 3), "float32", head.chunks)}
        with pytest.raises(
            DatasetError, match=r"key 'pointmap/head': encoded frames of dtype float32, expected float16"
        ):
            app.append(bad)
        pm = ep.steps.pointmaps["head"].copy()
        pm[2, 0, 0, 0] = np.nan
        with pytest.raises(FrameCodecError, match="1 hold NaN or inf"):
            encode_frames(pm, "pointmap", POINTMAP_CODEC)
        app.append(_encoded(ep))  # nothing of the refused chunks was kept
    assert len(Dataset(path)) == 6 and Dataset(path).n_frames("rgb", "head") == 6


# --------------------------------------------------------------------------------------------- pointmap codec


def _pointmap_compressor(path: Path) -> dict:
    return dict(zarr.open_group(str(path), mode="r")["data/pointmap_head"].compressor.get_config())


def test_the_pointmap_level_is_the_datasets_own(tmp_path: Path) -> None:
    """A new dataset records its pointmap codec (default or asked for); an append that names none uses it, one
    that names another fails on open and leaves the dataset as it was; every level reads the same maps."""
    from hommi.data.frame_codec import POINTMAP_CLEVEL, pointmap_codec
    from hommi.data.store import POINTMAP_CODEC_ATTR, dataset_pointmap_codec

    default, fast = tmp_path / "d.zarr", tmp_path / "fast.zarr"
    write(default, [small(0)])
    write(fast, [small(0)], pointmap_codec=pointmap_codec(1))
    assert read_json_attrs(default)[POINTMAP_CODEC_ATTR]["clevel"] == POINTMAP_CLEVEL == 2
    assert _pointmap_compressor(default) == read_json_attrs(default)[POINTMAP_CODEC_ATTR]
    assert _pointmap_compressor(fast)["clevel"] == 1 == dataset_pointmap_codec(fast)["clevel"]  # type: ignore[index]
    write(fast, [small(1)])  # names none: the dataset's level 1
    assert _pointmap_compressor(fast)["clevel"] == 1 and Dataset(fast).n_episodes == 2
    with pytest.raises(
        DatasetError, match=r"stores its pointmaps as Blosc zstd-1 \(bitshuffle\).*asked for Blosc zstd-4"
    ):
        DatasetWriter(fast, pointmap_codec=pointmap_codec(4))
    assert Dataset(fast).n_episodes == 2
    a, b = Dataset(default).episode(0).steps, Dataset(fast).episode(0).steps
    np.testing.assert_array_equal(a.pointmaps["head"], b.pointmaps["head"])


@pytest.mark.parametrize("name", ["old.zarr", "old.zarr.zip"])
def test_datasets_written_before_the_setting_keep_zstd_5(tmp_path: Path, name: str) -> None:
    """A dataset from before the ``pointmap_codec`` attribute (zstd-5 arrays, no attribute) reads as before;
    an append without a level keeps zstd-5 and records it; asking for another level fails clearly."""
    from hommi.data.frame_codec import LEGACY_POINTMAP_CLEVEL, pointmap_codec
    from hommi.data.store import POINTMAP_CODEC_ATTR, dataset_pointmap_codec

    stage = tmp_path / "stage.zarr"
    write(stage, [small(0)], pointmap_codec=pointmap_codec(LEGACY_POINTMAP_CLEVEL))
    root = zarr.open_group(str(stage), mode="a")
    attrs = dict(root.attrs.asdict())
    del attrs[POINTMAP_CODEC_ATTR]
    root.attrs.put(attrs)
    path = tmp_path / name
    if name.endswith(".zip"):
        with zipfile.ZipFile(path, "w") as zf:
            for f in sorted(stage.rglob("*")):
                if f.is_file():
                    zf.write(f, f.relative_to(stage).as_posix())
    else:
        stage.rename(path)
    assert POINTMAP_CODEC_ATTR not in read_json_attrs(path)
    assert dataset_pointmap_codec(path)["clevel"] == 5  # type: ignore[index]
    before = Dataset(path).episode(0).steps.pointmaps["head"]
    np.testing.assert_array_equal(before, small(0).steps.pointmaps["head"].astype(np.float32))
    with pytest.raises(DatasetError, match="zstd-5"):
        DatasetWriter(path, pointmap_codec=pointmap_codec(3))
    write(path, [small(1)])
    assert read_json_attrs(path)[POINTMAP_CODEC_ATTR]["clevel"] == 5
    ds = Dataset(path)
    np.testing.assert_array_equal(ds.episode(0).steps.pointmaps["head"], before)
    np.testing.assert_array_equal(
        ds.episode(1).steps.pointmaps["head"], small(1).steps.pointmaps["head"].astype(np.float32)
    )
