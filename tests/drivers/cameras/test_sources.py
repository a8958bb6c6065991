"""Camera sources through the named fakes of harvesters and VideoCapture: frames, colour order, capture times
on the robot clock, drops, missing and disconnected cameras, reconnect, stereo pairing."""

from __future__ import annotations

import inspect

import cv2
import numpy as np
import pytest

from common.calibration import CameraTiming
from services.drivers.cameras.errors import CameraError, CameraNotFound
from services.drivers.cameras.frames import to_rgb
from services.drivers.cameras.genicam import GenICamCamera, role_nodes
from services.drivers.cameras.pairing import StereoPairer
from services.drivers.cameras.reader import CameraReader
from services.drivers.cameras.source import GenICamSource, UvcSource
from services.drivers.cameras.timing import DeviceClock, FrameTimer
from services.drivers.cameras.uvc import UvcCamera
from tests.drivers.cameras.fakes import (
    FakeClock,
    FakeGenICamDevice,
    FakeHarvester,
    FakeImageAcquirer,
    FakeVideoCapture,
    mosaic_rggb,
)

MS = 1_000_000
RATE = 20.0
PERIOD = round(1e9 / RATE)


def colour_image(t_ns: int, w: int = 64, h: int = 48) -> np.ndarray:
    """A frame whose pixels encode nothing but a known colour (R, G, B distinct) and the frame's time."""
    img = np.zeros((h, w, 3), np.uint8)
    img[...] = (200, 100, 30)
    img[0, :8, :] = (t_ns // MS) % 251
    return img


def genicam_camera(
    clock: FakeClock, devices: list[FakeGenICamDevice], serial: str, role: str = "free_run", **src: object
) -> tuple[GenICamCamera, FakeHarvester]:
    h = FakeHarvester(devices)
    cam = GenICamCamera(
        serial,
        GenICamSource(serial=serial, **src),  # type: ignore[arg-type]
        producers=["/opt/fake/FakeGenTL.cti"],
        role=role,  # type: ignore[arg-type]
        rate_hz=RATE,
        now_ns=clock.now_ns,
        harvester_factory=lambda: h,
    )
    return cam, h


def test_fake_harvester_mirrors_the_real_interface() -> None:
    """The fake's signatures are harvesters 1.4's (the real package is installed with the 'cameras' extra)."""
    core = pytest.importorskip("harvesters.core")
    for real, fake in (
        (core.Harvester.create, FakeHarvester.create),
        (core.Harvester.add_file, FakeHarvester.add_file),
        (core.ImageAcquirer.fetch, FakeImageAcquirer.fetch),
        (core.ImageAcquirer.start, FakeImageAcquirer.start),
    ):
        assert list(inspect.signature(real).parameters) == list(inspect.signature(fake).parameters), real
    for name in ("timestamp_ns", "payload", "queue"):
        assert hasattr(core.Buffer, name)


def test_bayer_rg8_demosaics_to_rgb_order() -> None:
    rgb = colour_image(0)
    out = to_rgb(mosaic_rggb(rgb).reshape(-1), 64, 48, "BayerRG8")
    assert out.shape == (48, 64, 3)
    np.testing.assert_array_equal(out[24, 32], (200, 100, 30))
    np.testing.assert_array_equal(to_rgb(rgb[..., ::-1].reshape(-1).copy(), 64, 48, "BGR8")[5, 5], (200, 100, 30))
    with pytest.raises(CameraError, match="unsupported pixel format 'YUV422_8'"):
        to_rgb(rgb.reshape(-1), 64, 48, "YUV422_8")
    with pytest.raises(CameraError, match="needs 3072 bytes"):
        to_rgb(rgb.reshape(-1)[:100], 64, 48, "BayerRG8")


def test_missing_camera_names_the_serial_and_what_was_found() -> None:
    clock = FakeClock()
    devs = [FakeGenICamDevice("111", clock, colour_image), FakeGenICamDevice("222", clock, colour_image)]
    cam, _ = genicam_camera(clock, devs, "999")
    with pytest.raises(CameraNotFound, match=r"no device with serial '999'; devices found: \['111', '222'\]"):
        cam.open()


def test_unknown_node_is_a_clear_error() -> None:
    clock = FakeClock()
    cam, _ = genicam_camera(clock, [FakeGenICamDevice("111", clock, colour_image)], "111", node_settings={"Foo": 1})
    with pytest.raises(CameraError, match="GenICam node 'Foo' does not exist"):
        cam.open()


def test_roles_write_the_trigger_nodes() -> None:
    clock = FakeClock()
    dev = FakeGenICamDevice("111", clock, colour_image)
    cam, _ = genicam_camera(clock, [dev], "111", role="secondary", exposure_us=4000.0)
    cam.open()
    assert dev.nodes.TriggerSource.value == "Line3" and dev.nodes.TriggerMode.value == "On"
    assert dev.nodes.ExposureAuto.value == "Off" and dev.nodes.ExposureTime.value == 4000.0
    assert dict(role_nodes("primary", 20.0))["LineSource"] == "ExposureActive"
    cam.close()


def reader_for(cam: object, clock: FakeClock, timing: CameraTiming, errors: list[str]) -> CameraReader:
    clk = DeviceClock() if timing.stamp == "device" else None
    return CameraReader(
        cam,  # type: ignore[arg-type]
        FrameTimer(timing, clk),
        now_ns=clock.now_ns,
        read_timeout_s=0.2,
        stall_s=0.5,
        reconnect_s=0.3,
        clock_sync_s=0.5,
        on_error=errors.append,
    )


def poll_frames(reader: CameraReader, clock: FakeClock, n: int, max_polls: int = 1000) -> list:
    out = []
    for _ in range(max_polls):
        f = reader.poll()
        if f is not None:
            out.append(f)
            if len(out) == n:
                return out
        elif reader.state == "down":
            clock.advance(50 * MS)  # the reader waits for its retry time: let the fake clock run
    raise AssertionError(f"only {len(out)} of {n} frames; counts {reader.counts}")


def test_device_timestamps_map_to_exposure_on_the_robot_clock() -> None:
    """Device stamps (offset 5000 s, 20 ppm drift) mapped through latch samples land on the exposure time;
    latency_ms is then subtracted (here -2.5 ms: the stamp is 2.5 ms before mid-exposure)."""
    clock = FakeClock()
    dev = FakeGenICamDevice("111", clock, colour_image)
    cam, _ = genicam_camera(clock, [dev], "111")
    errors: list[str] = []
    r = reader_for(cam, clock, CameraTiming(stamp="device", latency_ms=-2.5), errors)
    frames = poll_frames(r, clock, 60)
    exp = dict(zip(range(len(dev.exposures)), dev.exposures, strict=True))
    err = [f.capture_ns - (exp[f.raw.frame_id] + round(2.5 * MS)) for f in frames]
    # until three latch samples (1 s) the drift is not estimated: 20 ppm x 1 s; then it is fitted
    assert max(abs(e) for e in err) < 30_000, err
    assert max(abs(e) for e in err[30:]) < 2_000, err[30:]
    assert r.counts["dropped"] == 0 and not errors
    np.testing.assert_array_equal(frames[0].raw.image[24, 32], (200, 100, 30))


def test_receive_stamps_minus_latency_and_drops_from_frame_ids() -> None:
    """Receive time minus the measured latency (the 8 ms transfer) is the exposure; a slow reader loses frames
    to buffer overrun and the frame-id gaps count them."""
    clock = FakeClock()
    dev = FakeGenICamDevice("111", clock, colour_image, transfer_ns=8 * MS)
    cam, _ = genicam_camera(clock, [dev], "111", buffers=2)
    r = reader_for(cam, clock, CameraTiming(stamp="receive", latency_ms=8.0), [])
    f = poll_frames(r, clock, 3)
    assert [x.capture_ns for x in f] == [dev.exposures[x.raw.frame_id] for x in f]
    clock.advance(10 * PERIOD)  # the reader stalls for 10 periods; only 2 buffers
    poll_frames(r, clock, 2)
    assert r.counts["dropped"] == 8


def test_unplug_reports_once_and_reconnects_without_restart() -> None:
    clock = FakeClock()
    dev = FakeGenICamDevice("111", clock, colour_image)
    cam, _h = genicam_camera(clock, [dev], "111")
    errors: list[str] = []
    r = reader_for(cam, clock, CameraTiming(stamp="device", latency_ms=0.0), errors)
    before = poll_frames(r, clock, 5)
    dev.plugged = False
    for _ in range(20):
        assert r.poll() is None
        clock.advance(50 * MS)
    assert r.state == "down" and r.counts["disconnects"] == 1
    assert len(errors) == 1 and "111" in errors[0] and "not reachable" in errors[0]
    assert r.counts["open_failures"] >= 1  # retried while unplugged, reported once
    dev.plugged = True
    after = poll_frames(r, clock, 5)
    assert r.counts["reconnects"] == 1 and r.state == "open"
    assert after[0].seq == before[-1].seq + 1  # one sequence across the outage
    assert after[0].capture_ns > before[-1].capture_ns
    assert len(errors) == 1


def test_stalled_camera_counts_as_disconnected() -> None:
    clock = FakeClock()
    dev = FakeGenICamDevice("111", clock, colour_image)
    cam, _ = genicam_camera(clock, [dev], "111", role="software")  # nobody triggers it: no frames
    r = reader_for(cam, clock, CameraTiming(stamp="receive", latency_ms=0.0), errs := [])
    for _ in range(5):
        r.poll()
    assert r.state == "down" and r.counts["timeouts"] >= 2 and "no frame for 0.5 s" in errs[0]


def test_hardware_triggered_pair_is_exposed_together_and_pairs() -> None:
    clock = FakeClock()
    left = FakeGenICamDevice("L", clock, colour_image, device_offset_ns=7_000_000_000, device_drift=-15e-6)
    right = FakeGenICamDevice("R", clock, colour_image, primary=left, transfer_ns=11 * MS)
    cl, _ = genicam_camera(clock, [left, right], "L", role="primary")
    cr, _ = genicam_camera(clock, [left, right], "R", role="secondary")
    t = CameraTiming(stamp="device", latency_ms=0.0)
    rl, rr = reader_for(cl, clock, t, []), reader_for(cr, clock, t, [])
    pairer = StereoPairer(1 * MS)
    pairs = []
    for _ in range(40):
        for side, r in ((0, rl), (1, rr)):
            f = r.poll()
            if f is not None:
                pairs += pairer.push(side, f)
    # the primary may expose once before the secondary started acquiring; after that every frame pairs
    assert len(pairs) >= 15 and pairer.unpaired[0] <= 1 and pairer.unpaired[1] == 0
    assert all(abs(a.capture_ns - b.capture_ns) < 50_000 for a, b in pairs)  # 50 us across two device clocks
    assert set(right.exposures) <= set(left.exposures)


def test_pairer_drops_the_older_frame_and_resyncs() -> None:
    from services.drivers.cameras.frames import RawFrame, TimedFrame

    raw = RawFrame(np.zeros((1, 1, 3), np.uint8), 0)

    def f(side: int, t_ms: float, seq: int) -> TimedFrame:
        return TimedFrame("L" if side == 0 else "R", seq, round(t_ms * MS), raw)

    p = StereoPairer(2 * MS, resync_after=3)
    assert p.push(0, f(0, 0, 0)) == []
    assert len(p.push(1, f(1, 1, 0))) == 1  # within 2 ms
    p.push(0, f(0, 50, 1))
    assert p.push(1, f(1, 100, 1)) == [] and p.unpaired == [1, 0]  # left 50 lost its partner
    # right runs 30 ms late from now on: never within tolerance -> resync after 3 mismatches
    for k in range(2, 6):
        p.push(0, f(0, 50 * k + 100, k))
        p.push(1, f(1, 50 * k + 130, k))
    assert p.resyncs >= 1 and p.take_resync() and not p.take_resync()


def test_uvc_camera_bgr_to_rgb_receive_timing_and_replug() -> None:
    clock = FakeClock()
    caps: list[FakeVideoCapture] = []
    state = {"present": True}

    def factory(device: str) -> FakeVideoCapture:
        c = FakeVideoCapture(clock, colour_image, transfer_ns=30 * MS, present=state["present"])
        caps.append(c)
        return c

    cam = UvcCamera(
        "wrist_left",
        UvcSource(device="/dev/fake0", width=64, height=48),
        rate_hz=RATE,
        now_ns=clock.now_ns,
        capture_factory=factory,
    )
    errors: list[str] = []
    r = reader_for(cam, clock, CameraTiming(stamp="receive", latency_ms=30.0), errors)
    fr = poll_frames(r, clock, 3)
    np.testing.assert_array_equal(fr[0].raw.image[24, 32], (200, 100, 30))
    assert [x.capture_ns for x in fr] == caps[0].exposures[:3]
    assert caps[0].props[cv2.CAP_PROP_BUFFERSIZE] == 1
    caps[0].unplugged = True
    state["present"] = False
    for _ in range(10):
        r.poll()
        clock.advance(50 * MS)
    assert r.state == "down" and len(errors) == 1 and "/dev/fake0" in errors[0]
    state["present"] = True
    poll_frames(r, clock, 2)
    assert r.counts["reconnects"] == 1


def test_uvc_resolution_mismatch_is_refused() -> None:
    clock = FakeClock()
    cam = UvcCamera(
        "w",
        UvcSource(device="/dev/fake0", width=1280, height=720),
        rate_hz=RATE,
        now_ns=clock.now_ns,
        capture_factory=lambda d: FakeVideoCapture(clock, colour_image),
    )
    with pytest.raises(CameraNotFound, match="delivers 64x48, configured 1280x720"):
        cam.open()


MONO_OFFSET = 7_000_000_000_123  # CLOCK_MONOTONIC as V4L2 reads it = robot clock + this (any offset maps)


def uvc_reader(
    clock: FakeClock, buffer_stamp: object, errors: list[str], latency_ms: float = 0.0
) -> tuple[CameraReader, list[FakeVideoCapture]]:
    caps: list[FakeVideoCapture] = []

    def factory(device: str) -> FakeVideoCapture:
        caps.append(FakeVideoCapture(clock, colour_image, transfer_ns=30 * MS, buffer_stamp=buffer_stamp))  # type: ignore[arg-type]
        return caps[-1]

    cam = UvcCamera(
        "wrist_left",
        UvcSource(device="/dev/fake0", width=64, height=48),
        rate_hz=RATE,
        now_ns=clock.now_ns,
        capture_factory=factory,
        monotonic_ns=lambda: clock.now_ns() + MONO_OFFSET,
    )
    return reader_for(cam, clock, CameraTiming(stamp="device", latency_ms=latency_ms), errors), caps


def test_uvc_buffer_timestamps_map_to_exposure_without_read_jitter() -> None:
    """V4L2 buffer stamps (CAP_PROP_POS_MSEC on CLOCK_MONOTONIC, offset from the robot clock) map onto the
    exposure exactly (1 us: the ms double), while reads scheduled 0-20 ms late would make receive stamps late."""
    clock = FakeClock()
    errors: list[str] = []
    r, caps = uvc_reader(clock, lambda k, e: (e + MONO_OFFSET) / 1e6, errors, latency_ms=-1.0)
    rng = np.random.default_rng(0)
    frames, late = [], []
    for _ in range(30):
        clock.advance(PERIOD + int(rng.uniform(0, 20) * MS))  # the next frame is there; the read comes late
        f = poll_frames(r, clock, 1)[0]
        frames.append(f)
        late.append(f.raw.receive_ns - 30 * MS - caps[0].exposures[-1])
    err = [f.capture_ns - round(1.0 * MS) - e for f, e in zip(frames, caps[0].exposures, strict=True)]
    assert max(abs(x) for x in err) < 1_000, err
    assert max(late) > 5 * MS  # what receive stamping would have carried
    assert r.counts["stamp_fallbacks"] == 0 and r.device_stamps is True and not errors


def test_uvc_buffer_timestamp_jumps_and_zeros_fall_back_counted_and_reported() -> None:
    """Unusable buffer stamps (a jump 2 s ahead = after receive, 2 s back = too old, 0 = none) fall back to
    receive time minus the transfer delay of the good frames (here exactly the exposure), each counted, the
    run reported once with its reason, the health flag down while it lasts and up again after."""
    bad = {10: 2e3, 11: 2e3, 12: -2e3, 13: None, 14: None}

    def stamp(k: int, e: int) -> float:
        if k in bad:
            j = bad[k]
            return 0.0 if j is None else (e + MONO_OFFSET) / 1e6 + j
        return (e + MONO_OFFSET) / 1e6

    clock = FakeClock()
    errors: list[str] = []
    r, caps = uvc_reader(clock, stamp, errors)
    flags = []
    frames = []
    for _ in range(20):
        frames += poll_frames(r, clock, 1)
        flags.append(r.device_stamps)
    assert [f.capture_ns for f in frames] == caps[0].exposures[:20]
    assert r.counts["stamp_fallbacks"] == 5 and r.counts["untimed"] == 0
    assert flags[9] is True and not any(flags[10:15]) and all(flags[15:])
    assert len(errors) == 1 and "wrist_left: unusable device timestamp" in errors[0]
    assert "after the frame was received" in errors[0] and "stamped on receive minus the transfer delay" in errors[0]


def test_uvc_without_buffer_timestamps_is_untimed_and_reported() -> None:
    """A driver that never gives buffer stamps (POS_MSEC 0) under timing.stamp 'device': nothing to fall back
    on, so frames are dropped as untimed and the reason is reported once (never a silent receive stamp)."""
    clock = FakeClock()
    errors: list[str] = []
    r, _ = uvc_reader(clock, None, errors)
    for _ in range(10):
        assert r.poll() is None
    assert r.counts["untimed"] == 10 and r.counts["frames"] == 0 and r.device_stamps is False
    assert len(errors) == 1 and "carries no device timestamp" in errors[0] and "timing.stamp 'receive'" in errors[0]
