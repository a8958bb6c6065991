"""Run the whole pipeline (sim, wbc, exec_bridge, policy_server) in lockstep through ``deploy.launch`` against
an external router, while recording targets, states and chunks from the test process."""

from __future__ import annotations

import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
import zenoh

from common import codec
from common.config import read_yaml
from common.keys import Keys
from common.schemas import ActionChunk, RobotState, WbcTarget
from tests.integration.procs import REPO, env, last_json_line

SMALL_SPEC = {
    "rgb/head": [128, 128, 3],
    "rgb/wrist_left": [96, 96, 3],
    "rgb/wrist_right": [96, 96, 3],
    "pointmap/head": [32, 32, 3],
}


def lockstep_config(
    tmp: Path, port: int, *, backend: dict[str, Any] | None = None, small: bool = True, scene: str = "empty"
) -> Path:
    cfg = read_yaml(REPO / "deploy" / "lockstep.yaml")
    cfg["common"]["zenoh"]["connect"] = [f"tcp/127.0.0.1:{port}"]
    cfg["router"]["listen"] = [f"tcp/127.0.0.1:{port}"]
    cfg["sim"]["scene"] = scene
    if backend is None or backend.get("name") != "expert":
        # the scripted/learned backends' tests move around the SDK's ready posture and need no ground truth
        cfg["sim"]["joints"] = {"initial_posture": "ready"}
        cfg["exec_bridge"]["privileged"] = False
    if small:
        cfg["sim"]["cameras"] = {
            "head": {"width": 128, "height": 128, "streams": ["rgb", "pointmap"]},
            "wrist_left": {"width": 96, "height": 96},
            "wrist_right": {"width": 96, "height": 96},
        }
    cfg["policy_server"]["backend"] = backend or {"name": "scripted", "options": {"obs_spec": SMALL_SPEC}}
    out = tmp / "pipeline.yaml"
    out.write_text(yaml.safe_dump(cfg))
    return out


@dataclass
class Recording:
    targets: list[WbcTarget] = field(default_factory=list)
    states: list[RobotState] = field(default_factory=list)
    chunks: list[ActionChunk] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def attach(self, s: zenoh.Session, keys: Keys) -> list[Any]:
        def make(kind: type, dest: list[Any]):  # type: ignore[no-untyped-def]
            def cb(sample: zenoh.Sample) -> None:
                msg = codec.decode(sample.payload.to_bytes(), kind)
                with self.lock:
                    dest.append(msg)

            return cb

        return [
            s.declare_subscriber(keys.wbc_target, make(WbcTarget, self.targets)),
            s.declare_subscriber(keys.robot_state, make(RobotState, self.states)),
            s.declare_subscriber(keys.policy_actions("bridge"), make(ActionChunk, self.chunks)),
        ]

    def tracking_errors_m(self, after_s: float = 1.0) -> np.ndarray:
        """|measured TCP - target TCP| at each tracking target's due time (start + duration), both hands."""
        with self.lock:
            states = {st.capture_ns: st for st in self.states}
            t0 = min(states) if states else 0
            errs = []
            for t in self.targets:
                due = t.start_ns + t.duration_ns
                st = states.get(due)
                if t.hold or st is None or due - t0 < after_s * 1e9:
                    continue
                errs.append(np.linalg.norm(st.ee_left[:3] - t.ee_left[:3]))
                errs.append(np.linalg.norm(st.ee_right[:3] - t.ee_right[:3]))
        return np.array(errs)


def run_launcher(config: Path, duration_s: float, timeout_s: float = 400.0) -> tuple[int, dict[str, Any], str]:
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "deploy.launch",
            "--config",
            str(config),
            "--duration",
            str(duration_s),
            "--external-router",
        ],
        cwd=REPO,
        env=env(),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    try:
        summary = last_json_line(p.stdout)
    except (ValueError, IndexError):
        summary = {}
    return p.returncode, summary, p.stderr
