"""The launcher's task summary: success, time to success from the episode's start, collisions (no processes)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from common import codec
from common.keys import Keys
from common.schemas import Health, SceneObjects
from deploy.launch import TaskWatch, realtime_warnings
from tests.messages import scene_objects


def _sample(o: SceneObjects) -> Any:
    payload = codec.encode(o)
    return SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: payload))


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


def test_task_summary_off_the_wire_validates_what_decides_and_ignores_invalid_messages() -> None:
    times: list[int] = []
    w = TaskWatch(times.append)
    start = {"episode_start_ns": 1_000_000_000}
    w.on_sample(_sample(scene_objects(capture_ns=2_000_000_000).model_copy(update=start)))
    w.on_sample(_sample(scene_objects(capture_ns=3_000_000_000).model_copy(update={**start, "collisions": 1})))
    s = w.summary()
    assert s is not None and not s["success"] and s["collisions"] == 1  # the newest message, validated for it
    bad = scene_objects(capture_ns=26_000_000_000).model_copy(update={**start, "success": True, "collisions": -1})
    w.on_sample(_sample(bad))  # would decide (a first success) but is invalid: ignored
    w.on_sample(_sample(bad.model_copy(update={"capture_ns": 26_500_000_000, "collisions": 2})))
    w.on_sample(_sample(bad.model_copy(update={"capture_ns": 27_000_000_000, "collisions": 2})))
    s = w.summary()
    assert s is not None and s["success"] and s["time_to_success_s"] == 25.5 and s["collisions"] == 2
    w.on_sample(_sample(scene_objects(capture_ns=30_000_000_000, episode=1)))  # a new episode starts over
    s = w.summary()
    assert s is not None and not s["success"] and s["episode"] == 1
    # the robot clock the launcher follows: every message's capture time, the invalid one's too (its envelope is)
    assert times == [2_000_000_000, 3_000_000_000, 26_000_000_000, 26_500_000_000, 27_000_000_000, 30_000_000_000]


def test_a_sim_that_fell_behind_real_time_is_a_warning_with_its_count_and_speed() -> None:
    assert realtime_warnings({}) == []  # no sim section (a robot deployment)
    assert realtime_warnings({"sim": {"counters": {"realtime_slips": 0}, "metrics": {"rtf": 1.0}}}) == []
    (w,) = realtime_warnings({"sim": {"counters": {"realtime_slips": 206}, "metrics": {"rtf": 0.793}}})
    assert "206 times" in w and "0.79" in w and "deploy/lockstep.yaml" in w
    (w,) = realtime_warnings({"sim": {"counters": {"realtime_slips": 3}, "metrics": {}}})  # no rtf yet
    assert "3 times" in w and "factor" not in w


def test_dropped_captures_are_a_warning_naming_each_camera() -> None:
    counters = {"realtime_slips": 0, "captures_dropped_head": 12, "captures_dropped_wrist_left": 3}
    (w,) = realtime_warnings({"sim": {"counters": counters, "metrics": {"rtf": 0.99}}})
    assert "head 12, wrist_left 3" in w and "below their configured rates" in w
    counters = {"realtime_slips": 0, "captures_dropped_head": 0}
    assert realtime_warnings({"sim": {"counters": counters}}) == []


def _health(service: str, **kw: Any) -> Health:
    return Health(service=service, state="ready", uptime_s=1.0, t_ns=1, **kw)


def test_an_interrupted_summary_reports_a_stopped_service_from_its_last_answer() -> None:
    from deploy.launch import _summary

    no_answer = SimpleNamespace(get=lambda *a, **k: [])  # every service already stopped by the signal
    keys = Keys("rby1")
    wbc = _health(
        "wbc", counters={"errors": 1, "ticks": 900}, metrics={"track_pos_err_mm_p95": 0.19, "solve_ms_p50": 1}
    )
    last_known = {"wbc": (9.0, wbc)}
    out = _summary(no_answer, keys, ["sim", "wbc"], 10.0, {}, interrupted=True, last_known=last_known)  # type: ignore[arg-type]
    assert out["interrupted"] is True
    assert out["services"]["sim"] == {"health": "stopped (interrupted)"}  # never answered: nothing to report
    w = out["services"]["wbc"]
    assert w["health"] == "stopped (interrupted)" and w["last_answer_sim_s"] == 9.0 and w["counters"]["ticks"] == 900
    assert out["wbc_tracking"] == {"track_pos_err_mm_p95": 0.19}
    assert out["errors"] == 1  # an error a service reported before it stopped is still an error
    # not interrupted: a service that does not answer is an error, whatever it said before
    out = _summary(no_answer, keys, ["wbc"], 10.0, {}, interrupted=False, last_known=last_known)  # type: ignore[arg-type]
    assert out["services"]["wbc"] == {"health": "no answer"} and out["errors"] == 1 and out["wbc_tracking"] == {}
