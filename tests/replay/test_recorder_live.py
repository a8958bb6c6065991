"""The recorder on a real zenoh network: drops counted under a stalled disk, the policy metadata stored, a clean
stop on SIGTERM, and a SIGKILLed recorder's file readable up to its last chunk."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from common import codec
from common.schemas import PolicyMeta
from recording.reader import RecordingReader
from services.recorder.config import RecorderConfig
from services.recorder.record import Recorder
from tests.conftest import free_port
from tests.exec_bridge.synth import meta, state_at
from tests.harness import client, client_config, router
from tests.integration.procs import REPO, env
from tests.replay.synth import KEYS

pytestmark = [pytest.mark.replay, pytest.mark.integration]  # zenoh sessions, processes


def _until(pred, timeout: float = 10.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise TimeoutError("condition not met")
        time.sleep(0.01)


def _live(s: zenoh.Session, name: str) -> bool:
    return any(r.ok is not None for r in s.liveliness().get(KEYS.live(name), timeout=0.5))


def test_a_stalled_writer_drops_new_samples_counts_them_and_memory_stays_bounded(tmp_path: Path) -> None:
    port = free_port()
    with router(port), client(port) as pub_s, client(port) as rec_s:
        cfg = RecorderConfig(zenoh=client_config(port), queue_max_messages=5, chunk_max_s=0.05)
        rec = Recorder(cfg, rec_s, tmp_path / "drops.mcap")
        gate = threading.Event()
        add = rec.writer.add
        rec.writer.add = lambda item: (gate.wait(10), add(item))[1]  # type: ignore[method-assign]  # a stuck disk
        rec.start()
        try:
            _until(lambda: _live(pub_s, "recorder"))
            pub = pub_s.declare_publisher(KEYS.robot_state)
            for k in range(40):
                pub.put(codec.encode(state_at(k, k)))
            _until(lambda: rec.queue.received == 40)
            assert rec.queue.peak_messages <= 5
            gate.set()
        finally:
            gate.set()
            summary = rec.stop()
    assert summary["received"] == 40 and summary["dropped"] >= 40 - 6  # 5 queued + at most 1 in the writer
    assert summary["written"] + summary["dropped"] == 40
    assert summary["dropped_by_key"] == {KEYS.robot_state: summary["dropped"]}
    r = RecordingReader(tmp_path / "drops.mcap")
    seqs = [codec.decode_any(m.data).seq for m in r.scan()]  # type: ignore[attr-defined]
    assert len(seqs) == summary["written"] and seqs == sorted(seqs) and seqs[0] == 0  # the oldest were kept
    stats = r.metadata["recorder_stats"]
    assert json.loads(stats["dropped"]) == summary["dropped"]


def test_policy_meta_is_fetched_when_the_server_appears_and_stored(tmp_path: Path) -> None:
    port = free_port()
    pm = meta()
    with router(port), client(port) as srv, client(port) as rec_s:
        rec = Recorder(RecorderConfig(zenoh=client_config(port)), rec_s, tmp_path / "meta.mcap")
        rec.start()
        q = srv.declare_queryable(KEYS.policy_meta, lambda query: query.reply(query.key_expr, codec.encode(pm)))
        token = srv.liveliness().declare_token(KEYS.live("policy_server"))
        try:
            _until(lambda: rec.model_id == pm.model_id)
        finally:
            summary = rec.stop()
            token.undeclare()
            q.undeclare()
    assert summary["model_id"] == "synthetic"
    r = RecordingReader(tmp_path / "meta.mcap")
    msgs = r.scan()
    assert PolicyMeta.model_validate_json(r.metadata["policy_meta"]["json"]) == pm
    assert [codec.decode(m.data, PolicyMeta) for m in msgs if m.topic == KEYS.policy_meta] == [pm]
    assert r.metadata["hommi"]["project_version"] and r.metadata["hommi"]["key"] == KEYS.all


def _spawn_recorder(port: int, out: Path, *sets: str) -> subprocess.Popen[str]:
    args = [sys.executable, "-m", "services.recorder.record", "--out", str(out)]
    args += ["--set", f"zenoh.connect=['tcp/127.0.0.1:{port}']", *[x for s in sets for x in ("--set", s)]]
    return subprocess.Popen(args, cwd=REPO, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _publish_until(s: zenoh.Session, stop: threading.Event, sent: list[float]) -> None:
    """Publish states seq 0, 1, ... until ``stop``; ``sent[k]`` is when seq ``k`` went out."""
    pub = s.declare_publisher(KEYS.robot_state)
    k = 0
    while not stop.is_set():
        pub.put(codec.encode(state_at(k, k)))
        sent.append(time.monotonic())
        k += 1
        stop.wait(0.002)
    pub.undeclare()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_recorder_process_stops_cleanly_on_sigterm_and_a_killed_one_leaves_a_readable_prefix(
    tmp_path: Path, sig: int
) -> None:
    port = free_port()
    out = tmp_path / "proc.mcap"
    with router(port), client(port) as s:
        p = _spawn_recorder(port, out, "chunk_max_s=0.1")
        try:
            _until(lambda: _live(s, "recorder"), 30)
            stop, sent = threading.Event(), list[float]()
            th = threading.Thread(target=_publish_until, args=(s, stop, sent))
            th.start()
            _until(lambda: len(sent) >= 300)
            time.sleep(0.3)  # let several 0.1 s chunks reach the disk before the signal (what is measured)
            t0 = time.monotonic()
            p.send_signal(sig)
            stdout, stderr = p.communicate(timeout=10)
            dt = time.monotonic() - t0
            stop.set()
            th.join(5)
        finally:
            if p.poll() is None:
                p.kill()
                p.communicate()
        assert not _live(s, "recorder") or sig == signal.SIGKILL
    r = RecordingReader(out)
    seqs = [codec.decode_any(m.data).seq for m in r.scan()]  # type: ignore[attr-defined]
    assert seqs == list(range(len(seqs))), "a gap-free prefix of what was published"
    if sig == signal.SIGTERM:
        assert p.returncode == 0, stderr[-2000:]
        assert dt < 2.0
        summary = json.loads(stdout.strip().splitlines()[-1])
        assert r.complete and not r.truncated and summary["written"] == len(seqs) and summary["dropped"] == 0
        assert len(seqs) >= 300
    else:
        assert p.returncode == -signal.SIGKILL
        # a kill loses at most the chunk in progress (chunk_max_s = 0.1 s; 0.5 s of slack for a loaded machine)
        assert not r.complete and len(seqs) >= sum(t < t0 - 0.5 for t in sent) > 0
