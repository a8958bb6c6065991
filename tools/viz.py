"""Offline viewing with rerun: a recording or a dataset episode, served to a browser or saved as ``.rrd``.

    python -m tools.viz --file run.mcap                      # serve; open the printed address (Ctrl-C stops)
    python -m tools.viz --file run.mcap --save run.rrd       # write a rerun file (open with `rerun run.rrd`)
    python -m tools.viz --dataset data.zarr.zip --episode 3  # one episode of a replay buffer

(``make viz FILE=...`` / ``make viz DATASET=... EPISODE=...``; the live pipeline is ``make viz`` alone.)
Serving keeps the whole file in the viewer's server: ``--memory-limit`` must hold it (the oldest data is dropped
beyond it, with a warning printed here).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from common.errors import HommiError


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m tools.viz", description=(__doc__ or "").split("\n\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--file", help="an MCAP recording (make record)")
    src.add_argument("--dataset", help="a dataset (this project's or the authors' replay buffer, hommi.data.store)")
    ap.add_argument("--episode", type=int, default=0, help="episode index in --dataset")
    ap.add_argument("--save", help="write this .rrd file instead of serving")
    ap.add_argument("--host", default=None, help="host name browsers use to reach this machine")
    ap.add_argument("--bind", default="0.0.0.0", help="interface of the gRPC stream")
    ap.add_argument("--grpc-port", type=int, default=9876)
    ap.add_argument("--web-port", type=int, default=9090)
    ap.add_argument("--memory-limit", default="4GiB", help="data the server keeps (a whole file must fit)")
    ap.add_argument("--no-robot", action="store_true", help="do not draw the robot meshes (no MJCF needed)")
    ap.add_argument("--mjcf", default=None, help="RB-Y1M MJCF (default: $HOMMI_RBY1_MJCF)")
    ap.add_argument("--jpeg-quality", type=int, default=80, help="0: raw images")
    args = ap.parse_args(argv)
    try:
        run(args)
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)


def run(args: argparse.Namespace) -> None:
    # rerun is imported only here, so `--help` and the rest of the project never pay for it.
    from viz import blueprint
    from viz.config import DrawConfig
    from viz.serve import close, new_recording, save_to, serve

    cfg = DrawConfig(robot=not args.no_robot, mjcf=args.mjcf, jpeg_quality=args.jpeg_quality)
    if args.file is not None:
        name = Path(args.file).stem
        bp = blueprint.live_blueprint(cfg.cameras, time_panel="expanded")
    else:
        from viz.dataset import episode_layout, open_dataset

        ds = open_dataset(args.dataset)
        name = f"{Path(args.dataset).name}:{args.episode}"
        bp = blueprint.dataset_blueprint(episode_layout(ds))
    rec = new_recording(recording_id=name)
    if args.save:
        save_to(rec, args.save, bp)
    else:
        addr = serve(
            rec,
            bp,
            bind=args.bind,
            grpc_port=args.grpc_port,
            web_port=args.web_port,
            advertise_host=args.host,
            memory_limit=args.memory_limit,
        )
        print(f"viz: open {addr.url}\nviz: on this machine {addr.local_url}", file=sys.stderr, flush=True)
    if args.file is not None:
        from viz.draw import Drawer
        from viz.recording import draw_recording
        from viz.robot import RobotKinematics

        drawer = Drawer(rec, cfg, RobotKinematics(cfg.mjcf, mesh_keep=cfg.mesh_keep) if cfg.robot else None)
        drawer.setup()
        summary: dict[str, object] = draw_recording(drawer, args.file).as_dict()
    else:
        from viz.dataset import draw_episode

        summary = draw_episode(rec, ds, args.episode, cfg).__dict__
    print(json.dumps(summary, default=str), flush=True)
    if args.save:
        close(rec)
        print(f"viz: wrote {args.save}", file=sys.stderr)
        return
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print("viz: serving until Ctrl-C", file=sys.stderr, flush=True)
    stop.wait()
    close(rec)


if __name__ == "__main__":
    main()
