"""Closed-loop evaluation CLI (``make eval``): N seeded lockstep episodes of a policy in a scene.

    python -m tools.evaluate --policy expert --scene laundry --episodes 20 [--out eval_out/laundry]
    python -m tools.evaluate --policy /path/to/ckpt --policy-config rgb_only --scene delivery --episodes 20

Writes results.json, results.md and results.png (and episode MCAPs with --mcap; with --rrd also a rerun
recording per episode, ``rerun <file>.rrd``, drawn from its MCAP by ``viz.recording.save_rrd``) into --out, shows
a progress bar on stderr and prints the aggregate as one JSON line on stdout. Exit code 0 when the run completed
(whatever the success rate), 2 for a bad argument, 1 when the pipeline failed. The work is ``evaluation.closed_loop``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pydantic import ValidationError

from common.errors import HommiError
from evaluation.closed_loop import EvalSpec, evaluate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.evaluate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", default="expert", help="'expert' or a hommi checkpoint directory")
    ap.add_argument("--policy-config", default=None, help="hommi preset of the checkpoint, e.g. rgb_only")
    ap.add_argument("--scene", default="laundry")
    ap.add_argument("--episodes", "-n", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=None, help="sim seconds per episode (default: the task's)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default eval_out/<policy>_<scene>)")
    ap.add_argument("--config", type=Path, default=None, help="base lockstep deployment (default deploy/lockstep.yaml)")
    ap.add_argument(
        "--cameras",
        choices=("auto", "full", "small"),
        default="auto",
        help="small: 128/96 px (the expert reads no images); auto (default): small for the expert without --mcap",
    )
    ap.add_argument("--mcap", action="store_true", help="record every episode to an MCAP file")
    ap.add_argument("--rrd", action="store_true", help="also a rerun .rrd per episode (implies --mcap; viz extra)")
    ap.add_argument("--set", action="append", default=[], metavar="SVC:KEY=VALUE", help="service overrides")
    args = ap.parse_args(argv)
    name = "expert" if args.policy == "expert" else Path(args.policy).name
    fields = {
        "policy": args.policy,
        "policy_config": args.policy_config,
        "scene": args.scene,
        "episodes": args.episodes,
        "first_seed": args.first_seed,
        "timeout_s": args.timeout,
        "out_dir": args.out or Path("eval_out") / f"{name}_{args.scene}",
        "cameras": args.cameras,
        "mcap": args.mcap or args.rrd,
        "sets": args.set,
    }
    if args.config is not None:
        fields["base_config"] = args.config
    try:
        spec = EvalSpec(**fields)
    except ValidationError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        report = evaluate(spec)
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    out: dict[str, object] = {"aggregate": report.aggregate, "files": report.files}
    if args.rrd:
        out["rrd"] = [str(p) for p in write_rrds([Path(e.mcap) for e in report.episodes if e.mcap])]
    print(json.dumps(out), flush=True)
    return 0


def write_rrds(mcaps: list[Path]) -> list[Path]:
    """A rerun recording next to each episode's MCAP (one robot model loaded for all of them)."""
    from tqdm import tqdm

    from viz.recording import save_rrd
    from viz.robot import RobotKinematics

    robot = RobotKinematics()
    out = []
    for m in tqdm(mcaps, desc="rrd", unit="ep", file=sys.stderr):
        save_rrd(m, m.with_suffix(".rrd"), robot=robot)
        out.append(m.with_suffix(".rrd"))
    return out


if __name__ == "__main__":
    sys.exit(main())
