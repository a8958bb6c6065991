"""An evaluation's report files: ``results.json`` (spec, aggregate, every episode), ``results.md`` (a table a
person reads) and ``results.png`` (per-episode time to success, tracking error and collisions)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from evaluation.closed_loop import EvalReport


def _fmt(v: object, nd: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def markdown(rep: EvalReport) -> str:
    a, s = rep.aggregate, rep.spec
    lo, hi = a["success_ci95"]
    lines = [
        f"# Evaluation: {s['policy']}{' (' + s['policy_config'] + ')' if s.get('policy_config') else ''} "
        f"on {s['scene']}",
        "",
        f"- success **{a['successes']}/{a['episodes']} = {100 * a['success_rate']:.1f} %** "
        f"(Wilson 95 % CI {100 * lo:.1f} - {100 * hi:.1f} %)",
        f"- time to success: mean {_fmt(a['time_to_success_s_mean'])} s, p50 {_fmt(a['time_to_success_s_p50'])} s "
        f"(timeout {_fmt(s.get('timeout_s'), 0)} s)",
        f"- robot-furniture collisions: {a['collisions_total']} in {a['episodes_with_collision']} episodes",
        f"- TCP tracking outside contact: p95 per episode, median {_fmt(a['tracking_mm_p95_median'])} mm, "
        f"worst {_fmt(a['tracking_mm_p95_max'])} mm",
        f"- bridge: {a['holds_total']} holds, {a['stale_dropped_total']} stale actions dropped, "
        f"{a['stale_executed_total']} executed",
        f"- speed: {_fmt(a['sim_s_per_wall_s'], 3)} sim-s per wall-s, {_fmt(a['wall_s_per_episode_mean'], 1)} wall-s "
        f"per episode; pipeline start {_fmt(a['startup_s'], 1)} s (= a fresh pipeline per episode), reset "
        f"{_fmt(a['reset_wall_s_mean'], 3)} s",
        "",
        "| ep | seed | success | time (s) | sim (s) | wall (s) | collisions | track p50 (mm) | track p95 (mm) "
        "| holds | stale dropped |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in rep.episodes:
        lines.append(
            f"| {e.episode} | {e.seed} | {_fmt(e.success)} | {_fmt(e.time_to_success_s, 1)} | {_fmt(e.sim_s, 1)} "
            f"| {_fmt(e.wall_s, 1)} | {e.collisions} | {_fmt(e.tracking_mm_p50)} | {_fmt(e.tracking_mm_p95)} "
            f"| {e.holds} | {e.stale_dropped} |"
        )
    return "\n".join(lines) + "\n"


def plot(rep: EvalReport, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = rep.episodes
    x = [e.seed for e in eps]
    fig, axes = plt.subplots(3, 1, figsize=(max(6.0, 0.4 * len(eps) + 3), 7.5), sharex=True)
    timeout = rep.spec.get("timeout_s")
    t = [e.time_to_success_s if e.success else e.sim_s for e in eps]
    colors = ["tab:green" if e.success else "tab:red" for e in eps]
    axes[0].bar(x, t, color=colors)
    axes[0].set_ylabel("time to success (s)\n(red: failed, run time)")
    if timeout:
        axes[0].axhline(timeout, color="k", lw=0.8, ls="--")
    a = rep.aggregate
    lo, hi = a["success_ci95"]
    axes[0].set_title(
        f"{rep.spec['policy']} on {rep.spec['scene']}: {a['successes']}/{a['episodes']} success "
        f"(95 % CI {100 * lo:.0f}-{100 * hi:.0f} %)"
    )
    p95 = [e.tracking_mm_p95 if e.tracking_mm_p95 is not None else 0.0 for e in eps]
    p50 = [e.tracking_mm_p50 if e.tracking_mm_p50 is not None else 0.0 for e in eps]
    axes[1].bar(x, p95, color="tab:blue", label="p95")
    axes[1].bar(x, p50, color="tab:cyan", label="p50")
    axes[1].axhline(10.0, color="k", lw=0.8, ls="--")
    axes[1].set_ylabel("TCP tracking outside\ncontact (mm)")
    axes[1].legend(loc="upper right", fontsize=8)
    axes[2].bar(x, [e.collisions for e in eps], color="tab:orange", label="collisions")
    axes[2].bar(x, [e.holds for e in eps], bottom=[e.collisions for e in eps], color="tab:gray", label="holds")
    axes[2].set_ylabel("collisions / holds")
    axes[2].set_ylim(0, max(1, *(e.collisions + e.holds for e in eps)) * 1.1)
    axes[2].set_xticks(x)
    axes[2].set_xlabel("seed")
    axes[2].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_reports(rep: EvalReport, out_dir: Path) -> dict[str, str]:
    files = {
        "json": str(out_dir / "results.json"),
        "markdown": str(out_dir / "results.md"),
        "plot": str(out_dir / "results.png"),
    }
    rep.files = files
    Path(files["markdown"]).write_text(markdown(rep))
    plot(rep, Path(files["plot"]))
    Path(files["json"]).write_text(json.dumps(rep.to_json(), indent=1))
    return files
