"""Per-episode checks (thresholds: ``QaConfig``). Each check gives a ``Verdict``; an episode with a failed verdict
is rejected and listed with the reasons in the session report, never dropped silently."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hommi.data.ingest.config import QaConfig


@dataclass(frozen=True)
class Verdict:
    check: str
    passed: bool
    value: float
    limit: float
    reason: str  # what was measured against what (shown in the report)

    def as_dict(self) -> dict:
        return asdict(self)


def _v(check: str, value: float, limit: float, reason: str, *, below: bool = True) -> Verdict:
    ok = bool(value <= limit) if below else bool(value >= limit)
    return Verdict(check, ok, float(value), float(limit), reason)


def tracking(side: str, t: np.ndarray, T: np.ndarray, qa: QaConfig) -> list[Verdict]:
    """Tracking jumps (speed, rotation rate between ARFrames) and frame gaps of one phone's raw poses."""
    dt = np.diff(t)
    if dt.size == 0:
        return [Verdict(f"{side}: tracking", False, 0.0, 0.0, "fewer than two poses")]
    v = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) / dt
    rel = Rotation.from_matrix(np.einsum("nji,njk->nik", T[:-1, :3, :3], T[1:, :3, :3]))
    w = rel.magnitude() / dt
    i, j = int(np.argmax(v)), int(np.argmax(w))
    return [
        _v(
            f"{side}: tracking jump (speed)",
            v[i],
            qa.max_speed_m_s,
            f"max {v[i]:.2f} m/s at t+{t[i] - t[0]:.2f} s (limit {qa.max_speed_m_s} m/s)",
        ),
        _v(
            f"{side}: tracking jump (rotation)",
            w[j],
            qa.max_angular_speed_rad_s,
            f"max {w[j]:.2f} rad/s at t+{t[j] - t[0]:.2f} s (limit {qa.max_angular_speed_rad_s} rad/s)",
        ),
        _v(
            f"{side}: frame gap",
            dt.max(),
            qa.max_frame_gap_s,
            f"longest gap between ARFrames {dt.max() * 1e3:.0f} ms (limit {qa.max_frame_gap_s * 1e3:.0f} ms)",
        ),
    ]


def missing_frames(side: str, n_missing: int, n_listed: int, qa: QaConfig) -> Verdict:
    f = n_missing / max(1, n_listed)
    return _v(
        f"{side}: missing video frames",
        f,
        qa.max_missing_frame_fraction,
        f"{n_missing} of {n_listed} listed main-video frames are not in the video "
        f"({f:.1%}, limit {qa.max_missing_frame_fraction:.1%})",
    )


def initial_layout(T_I_left: np.ndarray, T_I_right: np.ndarray, T_I_head: np.ndarray, qa: QaConfig) -> list[Verdict]:
    """iPhUMI's ``align_validate`` on the first aligned step's raw ARKit camera poses."""
    off = T_I_right[:3, 3] - T_I_left[:3, 3]
    d = float(np.linalg.norm(off))
    local = T_I_left[:3, :3].T @ off
    ang = float(np.degrees(Rotation.from_matrix(T_I_left[:3, :3].T @ T_I_right[:3, :3]).magnitude()))
    out = [
        _v(
            "initial gripper distance",
            d,
            qa.max_initial_gripper_distance_m,
            f"left-right {d:.3f} m (limit {qa.max_initial_gripper_distance_m} m)",
        )
    ]
    for ax, k, lim in zip("xyz", range(3), qa.max_initial_gripper_offset_m, strict=True):
        out.append(
            _v(
                f"initial gripper offset {ax}",
                abs(local[k]),
                lim,
                f"right phone at {ax} = {local[k]:+.3f} m in the left phone's frame (limit |{ax}| {lim} m)",
            )
        )
    out.append(
        _v(
            "initial gripper angle",
            ang,
            qa.max_initial_gripper_angle_deg,
            f"phones {ang:.1f} deg apart (limit {qa.max_initial_gripper_angle_deg} deg)",
        )
    )
    for side, T in (("left", T_I_left), ("right", T_I_right)):
        dh = float(np.linalg.norm(T[:3, 3] - T_I_head[:3, 3]))
        out.append(
            _v(
                f"initial {side}-head distance",
                dh,
                qa.max_initial_gripper_head_distance_m,
                f"{side} phone {dh:.3f} m from the head phone (limit {qa.max_initial_gripper_head_distance_m} m)",
            )
        )
    if qa.detect_flipped_hands:
        out.append(
            _v(
                "flipped hands",
                -local[0],
                0.0,
                f"right phone at x = {local[0]:+.3f} m in the left phone's frame "
                "(must be > 0: grippers in the wrong hands?)",
            )
        )
    return out


def depth(repeat: np.ndarray, t: np.ndarray, no_look_at: np.ndarray, qa: QaConfig) -> list[Verdict]:
    f = float(repeat.mean()) if repeat.size else 1.0
    run, longest, start = 0, 0.0, 0
    for i, r in enumerate(repeat):
        if r:
            if run == 0:
                start = i
            run += 1
            longest = max(longest, float(t[i] - t[max(0, start - 1)]))
        else:
            run = 0
    nl = float(no_look_at.mean()) if no_look_at.size else 1.0
    return [
        _v(
            "head: depth repeats",
            f,
            qa.max_depth_repeat_fraction,
            f"{f:.1%} of head depth frames repeat the previous one (limit {qa.max_depth_repeat_fraction:.0%})",
        ),
        _v(
            "head: depth gap",
            longest,
            qa.max_depth_gap_s,
            f"longest run of repeated depth {longest:.2f} s (limit {qa.max_depth_gap_s} s)",
        ),
        _v(
            "head: no look-at depth",
            nl,
            qa.max_no_look_at_fraction,
            f"{nl:.1%} of steps have no valid depth on the centre ray (limit {qa.max_no_look_at_fraction:.0%})",
        ),
    ]


def widths(
    side: str,
    raw: np.ndarray,
    t: np.ndarray,
    n_frames: int,
    t_span: tuple[float, float],
    lo: float,
    hi: float,
    qa: QaConfig,
) -> list[Verdict]:
    cov = raw.size / max(1, n_frames)
    tol = qa.width_range_tolerance_m
    out_f = float(np.mean((raw < lo - tol) | (raw > hi + tol))) if raw.size else 1.0
    edges = np.concatenate([[t_span[0]], t, [t_span[1]]]) if t.size else np.array(t_span)
    gap = float(np.diff(edges).max())
    return [
        _v(
            f"{side}: width coverage",
            cov,
            qa.min_width_coverage,
            f"{raw.size} of {n_frames} ultrawide frames give a width ({cov:.0%}, need {qa.min_width_coverage:.0%})",
            below=False,
        ),
        _v(
            f"{side}: width gap",
            gap,
            qa.max_width_gap_s,
            f"longest time without a width {gap:.2f} s (limit {qa.max_width_gap_s} s)",
        ),
        _v(
            f"{side}: widths out of range",
            out_f,
            qa.max_width_out_of_range_fraction,
            f"{out_f:.1%} of tag widths outside the calibration range [{lo * 1e3:.1f}, {hi * 1e3:.1f}] mm "
            f"+- {tol * 1e3:.0f} mm (limit {qa.max_width_out_of_range_fraction:.0%})",
        ),
    ]


def clock(side: str, offset_s: float, qa: QaConfig) -> Verdict:
    return _v(
        f"{side}: clock offset",
        abs(offset_s),
        qa.max_clock_offset_s,
        f"estimated {offset_s * 1e3:+.1f} ms against the reference (limit {qa.max_clock_offset_s * 1e3:.0f} ms)",
    )


def duration(n: int, fps: float, qa: QaConfig) -> Verdict:
    d = n / fps
    return _v(
        "duration", d, qa.min_duration_s, f"{d:.2f} s aligned on all phones (need {qa.min_duration_s} s)", below=False
    )


__all__ = ["Verdict", "clock", "depth", "duration", "initial_layout", "missing_frames", "tracking", "widths"]
