"""A recording (MCAP from ``make record``) drawn on its own robot-time timeline, scrubbable.

``draw_recording(drawer, path)`` feeds every message of the file, in file order, through the same ``Drawer`` the
live service uses (a frame is placed where the robot was at its capture time: its state arrived before it).
``save_rrd(mcap_path, rrd_path)`` writes the drawing to an ``.rrd`` file for ``rerun file.rrd`` or
``make viz FILE=file.rrd``-style viewing later (evaluation calls it per episode).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr

from common import codec
from common.errors import DecodeError
from common.schemas import SCHEMAS
from recording.reader import RecordingReader
from viz import blueprint
from viz.config import DrawConfig
from viz.draw import Drawer
from viz.robot import RobotKinematics
from viz.serve import close, new_recording, save_to

log = logging.getLogger("hommi.viz")


@dataclass
class RecordingSummary:
    """What a pass over a recording found and drew."""

    path: str
    messages: int = 0
    drawn: int = 0
    rejected: int = 0
    unknown_schemas: dict[str, int] = field(default_factory=dict)
    truncated: bool = False
    complete: bool = False
    t_first_ns: int | None = None
    t_last_ns: int | None = None

    def as_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


def draw_recording(
    drawer: Drawer, path: str | Path, *, progress: Callable[[int], None] | None = None
) -> RecordingSummary:
    """Draw every message of the MCAP file at ``path``; undecodable messages become events, never errors."""
    reader = RecordingReader(path)
    out = RecordingSummary(str(path))
    for i, m in enumerate(reader.messages()):
        out.messages += 1
        if progress is not None and i % 500 == 0:
            progress(i)
        cls = SCHEMAS.get(m.schema)
        if cls is None:
            out.unknown_schemas[m.schema] = out.unknown_schemas.get(m.schema, 0) + 1
            continue
        try:
            msg = codec.decode(m.data, cls)
        except DecodeError as e:
            out.rejected += 1
            drawer.event(f"{m.topic}: undecodable {m.schema}: {e}", "WARN", m.publish_time, "recording")
            continue
        if drawer.message(msg):
            out.drawn += 1
            out.t_first_ns = m.publish_time if out.t_first_ns is None else min(out.t_first_ns, m.publish_time)
            out.t_last_ns = m.publish_time if out.t_last_ns is None else max(out.t_last_ns, m.publish_time)
    out.truncated = reader.truncated
    out.complete = reader.complete
    if reader.truncated:
        drawer.event(f"recording ends early: {reader.error}", "WARN", out.t_last_ns, "recording")
    info = {name: meta for name, meta in reader.metadata.items() if name != "recorder_stats"}
    if info:
        drawer.rec.log(
            "recording/metadata",
            rr.TextDocument(json.dumps(info, indent=2, default=str), media_type="text/plain"),
            static=True,
        )
    return out


def save_rrd(
    mcap_path: str | Path,
    rrd_path: str | Path,
    *,
    cfg: DrawConfig | None = None,
    robot: RobotKinematics | None = None,
) -> RecordingSummary:
    """Draw the recording at ``mcap_path`` into the rerun file ``rrd_path`` (open it with ``rerun rrd_path``).

    ``robot`` can be passed to reuse one loaded model across many files (evaluation episodes); by default the
    model is loaded from ``cfg.mjcf`` / ``$HOMMI_RBY1_MJCF`` when ``cfg.robot`` is set.
    """
    cfg = cfg or DrawConfig()
    if robot is None and cfg.robot:
        robot = RobotKinematics(cfg.mjcf, mesh_keep=cfg.mesh_keep)
    rec = new_recording(recording_id=Path(mcap_path).stem, flush_s=1.0)
    save_to(rec, rrd_path, blueprint.live_blueprint(cfg.cameras, time_panel="expanded"))
    drawer = Drawer(rec, cfg, robot)
    drawer.setup()
    try:
        summary = draw_recording(drawer, mcap_path)
    finally:
        close(rec)
    log.info("saved rerun recording", extra={"rrd": str(rrd_path), **summary.as_dict()})
    return summary


__all__ = ["RecordingSummary", "draw_recording", "save_rrd"]
