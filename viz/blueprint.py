"""The default layouts: the live / recording view and the dataset-episode view.

Live and recordings: the 3D world (robot, head points, targets, chunk, gaze) large on the left with the plots
beneath; on the right the head camera (arm mask and look-at drawn over it), the two wrist cameras side by side
and the event log.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from viz import paths


def _plots() -> rrb.Horizontal:
    wbc = "plots/health/wbc"
    bridge = "plots/health/exec_bridge"
    return rrb.Horizontal(
        rrb.TimeSeriesView(
            name="WBC tracking error (mm)",
            origin=paths.PLOTS,
            contents=[f"{wbc}/track_pos_err_mm_last", f"{wbc}/track_pos_err_mm_p99"],
        ),
        rrb.TimeSeriesView(
            name="latency (ms)",
            origin=paths.PLOTS,
            contents=[
                f"{bridge}/rtt_ms_p50",
                f"{bridge}/slack_ms_p50",
                f"{bridge}/anchor_age_ms_p50",
                "plots/policy/**",
                "plots/health/policy_server/infer_ms_p50",
                f"{wbc}/solve_ms_p50",
            ],
        ),
        rrb.TimeSeriesView(name="gripper width (m)", origin=f"{paths.PLOTS}/gripper"),
    )


def world_view(name: str = "world", *, follow: str | None = f"{paths.ROBOT}/base") -> rrb.Spatial3DView:
    """The 3D view; the eye starts behind and above the robot, looking forward and down, following the base."""
    return rrb.Spatial3DView(
        name=name,
        origin=paths.WORLD,
        background=(38, 40, 46),
        eye_controls=rrb.EyeControls3D(
            position=(-1.9, 1.3, 2.1),
            look_target=(0.6, 0.0, 0.7),
            eye_up=(0.0, 0.0, 1.0),
            tracking_entity=follow,
        ),
    )


def live_blueprint(cameras: tuple[str, ...] = paths.DEFAULT_CAMERAS, *, time_panel: str = "collapsed") -> rrb.Blueprint:
    """Live: the time panel collapsed (the view follows the newest data); recordings: ``time_panel="expanded"``."""
    head = [c for c in cameras if c.startswith("head")][:1]
    others = [c for c in cameras if c not in head]
    right: list[rrb.View | rrb.Container] = [rrb.Spatial2DView(name=c, origin=paths.cam(c)) for c in head]
    if others:
        right.append(rrb.Horizontal(*[rrb.Spatial2DView(name=c, origin=paths.cam(c)) for c in others]))
    right.append(rrb.TextLogView(name="events", origin=paths.EVENTS))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(world_view(), _plots(), row_shares=[3, 1]),
            rrb.Vertical(*right, row_shares=[2.2, 1.3, 1.0][: len(right)]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state=time_panel),
        collapse_panels=True,
    )


def dataset_blueprint(layout: dict[str, str]) -> rrb.Blueprint:
    """An episode: the 3D paths and points on the left with the widths beneath, the three cameras on the right.
    ``layout`` maps camera ids to their entities (``viz.dataset.episode_layout``)."""
    cams = [rrb.Spatial2DView(name=c, origin=e) for c, e in layout.items() if c == "head"]
    wrists = [rrb.Spatial2DView(name=c, origin=e) for c, e in layout.items() if c != "head"]
    right: list[rrb.View | rrb.Container] = [*cams]
    if wrists:
        right.append(rrb.Horizontal(*wrists))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="episode", origin=paths.WORLD, background=(38, 40, 46)),
                rrb.TimeSeriesView(name="gripper width (m)", origin=f"{paths.PLOTS}/gripper"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(*right, row_shares=[2.2, 1.3][: len(right)]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="expanded", timeline=paths.STEP_TIMELINE),
        collapse_panels=True,
    )
