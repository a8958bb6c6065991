"""``make bench-sim`` runs to its JSON line: the light profile's SGBM timing renders on the plant's render thread
(it rendered on the caller's thread once, and closing the plant then failed with EGL_BAD_ACCESS)."""

from __future__ import annotations

import pytest

from services.sim.bench import run_profile


@pytest.mark.integration
def test_light_profile_reports_and_closes() -> None:
    out = run_profile("light", "laundry", 0.2, encode=True)
    assert out["bench"] == "sim" and out["sim_s"] == pytest.approx(0.2) and out["rtf"] > 0
    assert out["frames_published"] > 0 and set(out["render_ms"]) == {"head", "wrist_left", "wrist_right"}
    assert out["sgbm_ms"]["p50"] > 0 and out["encode_ms_per_step"]["p50"] >= 0
    # the loop thread's CPU per 10 ms step is part of the process's CPU per sim second
    main_core_s_per_sim_s = out["main_thread_cpu_ms_per_step"] / 10.0
    assert 0 < main_core_s_per_sim_s <= out["cpu_core_s_per_sim_s"] + 0.01
