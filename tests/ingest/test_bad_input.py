"""Each bad input gives a clear error naming the file and what is wrong (or a QA rejection with its reason), and
nothing of that demonstration is written; a killed ingest leaves the dataset valid and a re-run completes it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.run import ingest
from hommi.data.store import Dataset, read_json_attrs

CFG = IngestConfig(workers=1)


def _json(src: Path, side: str) -> Path:
    return next(src.rglob(f"*_demonstration_{side}.json"))


def _edit(p: Path, fn) -> None:
    d = json.loads(p.read_text())
    fn(d)
    p.write_text(json.dumps(d))


def _one_error(src: Path, out: Path, cfg: IngestConfig = CFG) -> str:
    res = ingest(src, out, cfg, progress=False)
    assert [e.status for e in res.episodes] == ["error"], [(e.status, e.reasons) for e in res.episodes]
    assert not out.exists() or Dataset(out).n_episodes == 0  # nothing half-written
    return res.episodes[0].reasons[0]


@pytest.mark.parametrize("workers", [1, 2])  # 2: its frames are being decoded while the plan runs
def test_truncated_video(copy_src, tmp_path: Path, workers: int) -> None:
    src = copy_src()
    v = next(src.rglob("*_demonstration_right_rgb.mp4"))
    data = v.read_bytes()
    v.write_bytes(data[: len(data) // 2])
    msg = _one_error(src, tmp_path / "o.zarr", IngestConfig(workers=workers))
    assert v.name in msg and ("cannot be read" in msg or "truncated" in msg), msg


def test_depth_pose_count_mismatch(copy_src, tmp_path: Path) -> None:
    src = copy_src()
    d = next(src.rglob("*_demonstration_head_depth.raw"))
    with open(d, "r+b") as f:
        f.truncate(d.stat().st_size - 256 * 192 * 2 * 3 - 100)
    msg = _one_error(src, tmp_path / "o.zarr")
    assert d.name in msg and "depthTimes" in msg, msg


def test_missing_side(copy_src, tmp_path: Path) -> None:
    src = copy_src()
    for p in _json(src, "head").parent.iterdir():
        p.unlink()
    msg = _one_error(src, tmp_path / "o.zarr")
    assert "sidesPresent" in msg and "head" in msg, msg


@pytest.mark.parametrize(
    ("what", "edit", "expect"),
    [
        ("non-monotonic", lambda d: d["poseTimes"].__setitem__(10, d["poseTimes"][5]), "not monotonic"),
        ("duplicated", lambda d: d["poseTimes"].__setitem__(10, d["poseTimes"][9]), "duplicated"),
        (
            "clock jump",
            lambda d: d.__setitem__(
                "poseTimes", d["poseTimes"][:50] + [t.replace("T00:41:", "T00:42:") for t in d["poseTimes"][50:]]
            ),
            "clock jump",
        ),
        ("NaN pose", lambda d: d["poseTransforms"][7][0].__setitem__(3, float("nan")), "NaN"),
        ("count mismatch", lambda d: d.__setitem__("rgbTimes", d["rgbTimes"][:-3]), "rgbTimes"),
    ],
)
def test_json_errors(copy_src, tmp_path: Path, what: str, edit, expect: str) -> None:
    src = copy_src()
    p = _json(src, "left")
    raw = p.read_text().replace("NaN", "null")
    d = json.loads(raw)
    edit(d)
    p.write_text(json.dumps(d))  # json.dumps writes NaN for float('nan'), like a broken exporter would
    msg = _one_error(src, tmp_path / "o.zarr")
    assert p.name in msg and expect in msg, (what, msg)


def test_flipped_hands_rejected(copy_src, tmp_path: Path) -> None:
    src = copy_src()
    pl, pr = _json(src, "left"), _json(src, "right")
    dl, dr = json.loads(pl.read_text()), json.loads(pr.read_text())
    # the phones swapped hands: each JSON holds the other's motion (times kept)
    n = min(len(dl["poseTransforms"]), len(dr["poseTransforms"]))
    dl["poseTransforms"][:n], dr["poseTransforms"][:n] = dr["poseTransforms"][:n], dl["poseTransforms"][:n]
    pl.write_text(json.dumps(dl))
    pr.write_text(json.dumps(dr))
    out = tmp_path / "o.zarr"
    res = ingest(
        src, out, CFG.model_copy(update={"clock": CFG.clock.model_copy(update={"correct": False})}), progress=False
    )
    e = res.episodes[0]
    assert e.status == "rejected" and any(r.startswith("flipped hands") for r in e.reasons), e.reasons
    assert not out.exists()


def test_tracking_jump_rejected(copy_src, tmp_path: Path) -> None:
    src = copy_src()

    def jump(d: dict) -> None:
        for T in d["poseTransforms"][80:]:
            T[0][3] += 0.3  # 30 cm in one frame = 18 m/s

    _edit(_json(src, "right"), jump)
    res = ingest(
        src,
        tmp_path / "o.zarr",
        CFG.model_copy(update={"clock": CFG.clock.model_copy(update={"correct": False})}),
        progress=False,
    )
    e = res.episodes[0]
    assert e.status == "rejected" and any("right: tracking jump (speed)" in r for r in e.reasons), e.reasons


@pytest.mark.parametrize("workers", [1, 2])  # 2: its frames are being decoded while the plan runs
def test_depth_gap_rejected(copy_src, tmp_path: Path, workers: int) -> None:
    src = copy_src()
    _edit(
        _json(src, "head"),
        lambda d: d.__setitem__("depthFrameIsRepeat", [i % 2 == 1 for i in range(len(d["depthTimes"]))]),
    )
    out = tmp_path / "o.zarr"
    res = ingest(src, out, IngestConfig(workers=workers), progress=False)
    e = res.episodes[0]
    assert e.status == "rejected" and any("head: depth repeats" in r for r in e.reasons), e.reasons
    assert not out.exists()


def test_rerun_skips_and_changed_inputs_replace_the_episode(ingested, session_src, tmp_path: Path) -> None:
    """Same inputs and config: skipped. Changed config: re-ingested, replacing the episode in place (or stale and
    kept with replace_changed=False). Changed so that QA rejects it: the old episode is removed."""
    import shutil

    from hommi.data.ingest.run import REMOVED

    out = tmp_path / "ds.zarr"
    shutil.copytree(ingested[1], out)  # the session fixture's dataset stays as it is
    before = Dataset(out)
    name, old_fp, n = before.episodes[0].meta.name, before.episodes[0].meta.ingest_fingerprint, len(before)
    again = ingest(session_src.root, out, IngestConfig(workers=2), progress=False)
    assert [e.status for e in again.episodes] == ["skipped"]
    authors = IngestConfig(workers=2, look_at_rule="authors")
    kept = ingest(session_src.root, out, authors.model_copy(update={"replace_changed": False}), progress=False)
    assert [e.status for e in kept.episodes] == ["stale"] and not kept.ok
    assert Dataset(out).episodes[0].meta.ingest_fingerprint == old_fp
    changed = ingest(session_src.root, out, authors, progress=False)
    assert [e.status for e in changed.episodes] == ["replaced"] and changed.ok
    ds = Dataset(out)
    assert [e.meta.name for e in ds.episodes] == [name] and len(ds) == n and ds.dead_rows == n
    meta = ds.episodes[0].meta
    assert meta.ingest_fingerprint not in ("", old_fp) and meta.ingest_config["look_at_rule"] == "authors"
    assert not np.array_equal(ds.low_dim.look_at[ds.episodes[0].start :], before.low_dim.look_at[:n])
    strict = authors.model_copy(update={"qa": authors.qa.model_copy(update={"min_duration_s": 100.0})})
    rejected = ingest(session_src.root, out, strict, progress=False)
    e = rejected.episodes[0]
    assert e.status == "rejected" and REMOVED in e.reasons and any("duration" in r for r in e.reasons)
    assert read_json_attrs(out)["n_episodes"] == 0
    back = ingest(session_src.root, out, IngestConfig(workers=2), progress=False)  # into the emptied dataset
    assert [e.status for e in back.episodes] == ["written"] and Dataset(out).n_episodes == 1


def test_source_untouched(ingested, session_src) -> None:
    files = sorted(p for p in session_src.root.rglob("*") if p.is_file())
    assert all(not p.name.endswith((".zarr", ".lock")) for p in files)
    assert not any(p.suffix == ".zarr" for p in session_src.root.rglob("*"))


@pytest.mark.integration
def test_killed_ingest_leaves_a_valid_dataset(session_src, tmp_path: Path) -> None:
    """Two demonstrations; kill the ingest while it writes the second: the first stays, a re-run adds the second."""
    import shutil

    src = tmp_path / "two"
    shutil.copytree(session_src.root, src)
    for p in [p for p in src.rglob("*_12345_synthetic_demonstration_*") if p.is_file()]:
        q = p.parent.parent / p.parent.name.replace("_12345_", "_54321_") / p.name.replace("_12345_", "_54321_")
        q.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(p, q)
    out = tmp_path / "k.zarr"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    cmd = [
        sys.executable,
        "-m",
        "hommi.data.ingest",
        str(src),
        str(out),
        "-q",
        "--no-plots",
        "--set",
        "workers=1",
        "--set",
        "chunk_s=0.5",
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            attrs = out / ".zattrs"
            if attrs.exists() and json.loads(attrs.read_text()).get("n_episodes", 0) >= 1:
                time.sleep(0.3)  # inside the second episode
                break
            time.sleep(0.05)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    ds = Dataset(out)
    assert 1 <= ds.n_episodes <= 2
    ds.validate_frames()
    n_before = ds.n_episodes
    res = ingest(src, out, IngestConfig(workers=1), progress=False)
    assert sorted(e.status for e in res.episodes) == sorted(["skipped"] * n_before + ["written"] * (2 - n_before))
    assert Dataset(out).n_episodes == 2
    assert np.all(np.diff(Dataset(out).low_dim.timestamps_ns[: Dataset(out).episodes[0].end]) > 0)


def test_missing_calibration(copy_src, tmp_path: Path) -> None:
    src = copy_src()
    for p in [p for p in src.rglob("*_grippercalibration_right*") if p.is_file()]:
        p.unlink()
    msg = _one_error(src, tmp_path / "o.zarr")
    assert "gripper calibration recording" in msg and "right gripper" in msg and _json(src, "right").name in msg, msg


def test_names_and_layout() -> None:
    from hommi.data.iphone.layout import RecordingName, format_time, parse_times

    n = RecordingName.parse("2026-04-30T00-41-19.500Z_34925_test-data-042926_demonstration_left")
    assert n is not None and n.prefix == "2026-04-30T00-41-19.500Z_34925_test-data-042926_demonstration"
    assert n.side == "left" and n.session == "test-data-042926" and n.date_dir == "2026-04-30"
    assert RecordingName.parse("2026-04-30T00-41-19.500Z_34925_demonstration_left") is None
    t = 1777509679.5
    assert format_time(t) == "2026-04-30T00:41:19.500Z" and parse_times([format_time(t)], "x")[0] == t
    with pytest.raises(ValueError, match="time zone"):
        parse_times(["2026-04-30T00:41:19.500"], "poseTimes")


def test_the_pointmap_level_is_a_setting_of_the_dataset(ingested, session_src, tmp_path: Path) -> None:
    """pointmap_clevel: a new dataset takes it (recorded in its attributes and the episode's config, not in the
    fingerprint); a re-run with it unset or equal skips; a re-run asking for another level fails before any
    work, naming both, and leaves the dataset as it was; the maps decode the same at every level."""
    import shutil

    import zarr

    from hommi.data.episode import DatasetError

    fast = tmp_path / "fast.zarr"
    res = ingest(session_src.root, fast, IngestConfig(workers=1, pointmap_clevel=1), progress=False)
    assert [e.status for e in res.episodes] == ["written"]
    assert read_json_attrs(fast)["pointmap_codec"]["clevel"] == 1
    assert zarr.open_group(str(fast), mode="r")["data/pointmap_head"].compressor.clevel == 1
    ref = Dataset(ingested[1])
    assert read_json_attrs(ingested[1])["pointmap_codec"]["clevel"] == 2  # the default for a new dataset
    ds = Dataset(fast)
    assert ds.episodes[0].meta.ingest_config["pointmap_clevel"] == 1
    assert ds.episodes[0].meta.ingest_fingerprint == ref.episodes[0].meta.ingest_fingerprint
    np.testing.assert_array_equal(ds.episode(0).steps.pointmaps["head"], ref.episode(0).steps.pointmaps["head"])
    for cfg in (IngestConfig(workers=1), IngestConfig(workers=1, pointmap_clevel=1)):
        assert [e.status for e in ingest(session_src.root, fast, cfg, progress=False).episodes] == ["skipped"]
    out = tmp_path / "ds.zarr"
    shutil.copytree(ingested[1], out)
    files = sorted(p.relative_to(out) for p in out.rglob("*"))
    with pytest.raises(DatasetError, match=r"Blosc zstd-2 \(bitshuffle\).*pointmap_clevel 5"):
        ingest(session_src.root, out, IngestConfig(workers=2, pointmap_clevel=5), progress=False)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == files


@pytest.mark.parametrize("encode_in", ["workers", "writer"])
def test_another_rgb_codec_than_the_dataset_s_fails_before_any_work(
    ingested, session_src, tmp_path: Path, encode_in: str
) -> None:
    """A dataset has one RGB codec: asking to append JPEG-XL to a JPEG dataset fails before any work, naming both,
    and leaves the dataset as it was (it used to fail after encoding every frame in workers mode, and the writer
    mode silently stored the dataset's codec instead)."""
    import shutil

    from hommi.data.episode import DatasetError

    out = tmp_path / "ds.zarr"
    shutil.copytree(ingested[1], out)
    files = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    cfg = IngestConfig(workers=2, image_codec="jpegxl", encode_in=encode_in)  # type: ignore[arg-type]
    with pytest.raises(DatasetError, match=r"imagecodecs_jpeg.*rgb_.*image_codec 'jpegxl'.*imagecodecs_jpegxl"):
        ingest(session_src.root, out, cfg, progress=False)
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == files
