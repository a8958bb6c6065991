"""The session report: ``<report_dir>/report.md`` with PNG plots per episode (matplotlib, Agg): 3D paths of both
TCPs and the head camera, the gripper widths, the look-at labels (both rules) and the look-at points of the next
second projected into head camera frames, and every QA verdict; rejected and failed demonstrations with reasons."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hommi.data.ingest.human import EpisodePlan
from hommi.data.ingest.run import SessionResult
from hommi.data.iphone import video


def esc(s: str) -> str:
    """Text safe inside a Markdown table cell."""
    return str(s).replace("|", "\\|").replace("\n", " ")


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _paths_png(plan: EpisodePlan, path: Path) -> None:
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for T, label, c in (
        (plan.T_left, "left TCP", "tab:blue"),
        (plan.T_right, "right TCP", "tab:red"),
        (plan.T_head_camera, "head camera", "tab:green"),
    ):
        p = T[:, :3, 3]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], label=label, color=c)
        ax.scatter(*p[0], color=c, marker="o")
    la = plan.look_at
    ax.plot(la[:, 0], la[:, 1], la[:, 2], label="look-at", color="tab:orange", lw=0.8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7)
    ax.set_title("paths (world, z up; o = start)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _series_png(plan: EpisodePlan, path: Path) -> None:
    t = plan.t - plan.t[0]
    fig, axs = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    for k, (side, c) in enumerate((("left", "tab:blue"), ("right", "tab:red"))):
        axs[0].plot(t, plan.widths[:, k] * 1e3, color=c, label=f"{side} (grid)")
        ts, ws = plan.width_samples.get(side, (np.zeros(0), np.zeros(0)))
        axs[0].plot(ts - plan.t[0], ws * 1e3, ".", color=c, ms=3, label=f"{side} (tags)")
    axs[0].set_ylabel("width (mm)")
    axs[0].legend(fontsize=7, ncol=2)
    for rule, z in plan.look_at_both.items():
        axs[1].plot(t, z, label=f"look-at depth, {rule} rule")
    axs[1].set_ylabel("depth (m)")
    axs[1].set_xlabel("time (s)")
    axs[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _lookat_png(plan: EpisodePlan, path: Path, n_views: int = 3) -> None:
    head = next(s for s in plan.streams if s.camera == "head")
    n = plan.t.size
    steps = np.linspace(0, max(0, n - 1 - 60), n_views).astype(int)
    fig, axs = plt.subplots(1, n_views, figsize=(4 * n_views, 3.2))
    K = None
    if head.K_depth is not None and head.depth_hw is not None:
        s = head.video.width / head.depth_hw[1]
        K = head.K_depth.copy()
        K[:2] *= s
    for ax, k in zip(np.atleast_1d(axs), steps, strict=False):
        fi = int(head.frame_for_step[k])
        img = next(iter(video.decode_range(head.video, fi, fi)))[1]
        ax.imshow(img)
        if K is not None:
            Tinv = np.linalg.inv(plan.T_head_camera[k])
            pts = plan.look_at[k : k + 60] @ Tinv[:3, :3].T + Tinv[:3, 3]
            pts = pts[pts[:, 2] > 0]
            uv = pts @ K.T
            uv = uv[:, :2] / uv[:, 2:]
            ax.plot(uv[:, 0], uv[:, 1], "-", color="orange", lw=1.5)
            ax.plot(uv[:1, 0], uv[:1, 1], "o", color="red", ms=5)
        ax.set_title(f"step {k}: look-at now (red) and next 1 s", fontsize=8)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_report(result: SessionResult, out_dir: str | Path, *, plots: bool = True) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Ingest report",
        "",
        f"- source: `{result.source}`",
        f"- dataset: `{result.dataset}`",
        f"- wall time: {result.wall_s:.1f} s",
        f"- episodes: {result.count('written')} written, {result.count('replaced')} replaced (inputs or config "
        f"changed), {result.count('skipped')} skipped (already there), "
        f"{result.count('rejected')} rejected (QA), {result.count('error')} failed (input errors), "
        f"{result.count('stale')} stale",
        "",
        "| demonstration | status | steps | reasons |",
        "|---|---|---|---|",
    ]
    for e in result.episodes:
        reasons = "<br>".join(esc(r) for r in e.reasons) or "-"
        lines.append(f"| {esc(e.name)} | **{e.status}** | {e.steps} | {reasons} |")
    if result.ignored:
        lines += ["", "Ignored files:", ""] + [f"- {esc(x)}" for x in result.ignored]
    for e in result.episodes:
        p = e.plan
        if p is None:
            continue
        slug = _slug(e.name)
        lines += [
            "",
            f"## {esc(e.name)} ({e.status})",
            "",
            f"{p.t.size} steps, {p.t.size / 60.0:.2f} s at the grid rate.",
            "",
        ]
        lines += ["| phone | clock offset (ms) | correlation | applied |", "|---|---|---|---|"]
        for c in p.clock:
            lines.append(f"| {c.side} | {c.offset_s * 1e3:+.2f} | {c.correlation:.3f} | {c.note} |")
        lines += ["", "| check | verdict | value | limit | detail |", "|---|---|---|---|---|"]
        for v in p.verdicts:
            lines.append(
                f"| {esc(v.check)} | {'pass' if v.passed else '**FAIL**'} | {v.value:.4g} | {v.limit:.4g} "
                f"| {esc(v.reason)} |"
            )
        if plots:
            _paths_png(p, out / f"{slug}_paths.png")
            _series_png(p, out / f"{slug}_series.png")
            _lookat_png(p, out / f"{slug}_lookat.png")
            lines += [
                "",
                f"![paths]({slug}_paths.png) ![widths and look-at depth]({slug}_series.png)",
                "",
                f"![look-at]({slug}_lookat.png)",
            ]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


__all__ = ["write_report"]
