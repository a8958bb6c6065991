"""The launcher's task summary: success, time to success from the episode's start, collisions (no processes)."""

from __future__ import annotations

from deploy.launch import TaskWatch
from tests.messages import scene_objects


def test_task_summary_reports_the_first_success_of_the_current_episode() -> None:
    w = TaskWatch()
    assert w.summary() is None
    w.on_objects(scene_objects(capture_ns=2_000_000_000).model_copy(update={"episode_start_ns": 1_000_000_000}))
    s = w.summary()
    assert s is not None and not s["success"] and s["time_to_success_s"] is None
    hit = scene_objects(capture_ns=26_500_000_000).model_copy(
        update={"episode_start_ns": 1_000_000_000, "success": True, "collisions": 2}
    )
    w.on_objects(hit)
    w.on_objects(hit.model_copy(update={"capture_ns": 27_000_000_000}))  # still a success: the first counts
    s = w.summary()
    assert s is not None and s["success"] and s["time_to_success_s"] == 25.5 and s["collisions"] == 2
    w.on_objects(scene_objects(capture_ns=30_000_000_000, episode=1))  # a new episode starts over
    s = w.summary()
    assert s is not None and not s["success"] and s["episode"] == 1
