"""Where the drawing goes: a served web viewer (gRPC stream + the viewer's web page) and/or an ``.rrd`` file.

``serve(rec, ...)`` hosts rerun's gRPC server (``GrpcServerSink``: it keeps up to ``memory_limit`` of data for
viewers that connect late, dropping the oldest beyond it) and the web viewer's page, and returns the URL to open.
The page must be given the stream's address (``?url=rerun+http://HOST:GRPC/proxy``); the bare page shows the
welcome screen. A browser on another machine loads the page from ``http://HOST:WEB`` and then connects to the gRPC
port from that origin, so ``http://HOST:*`` is added to the server's allowed CORS origins for every advertised
host (rerun allows only localhost by default, and a refused page silently stays on the welcome screen).
rerun's web server always listens on all interfaces; ``bind`` applies to the gRPC server.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import rerun as rr
import rerun.blueprint as rrb

APP_ID = "hommi"


@dataclass(frozen=True)
class ViewerAddress:
    """What to open: ``url`` (web viewer connected to the stream) and ``grpc`` (for a native ``rerun`` viewer)."""

    url: str
    grpc: str
    local_url: str


def grpc_uri(host: str, port: int) -> str:
    return f"rerun+http://{host}:{port}/proxy"


def viewer_url(host: str, web_port: int, grpc_port: int) -> str:
    return f"http://{host}:{web_port}/?url={quote(grpc_uri(host, grpc_port), safe='')}"


def default_host() -> str:
    """The name other machines can reach this one by (its host name)."""
    return socket.gethostname() or "localhost"


def new_recording(recording_id: str | None = None, app_id: str = APP_ID, *, flush_s: float = 0.2) -> rr.RecordingStream:
    """A recording stream that batches what is logged for ``flush_s`` before sending it: a viewer ingests each
    batch per entity as one chunk, and many tiny chunks (rerun's default: every 8 ms) are what a browser on a
    busy CPU falls behind on. Live, 0.2 s of added delay; files can batch longer."""
    batching = rr.ChunkBatcherConfig(flush_tick=flush_s, flush_num_bytes=8 << 20)
    return rr.RecordingStream(app_id, recording_id=recording_id, batcher_config=batching)


def serve(
    rec: rr.RecordingStream,
    blueprint: rrb.Blueprint,
    *,
    bind: str = "0.0.0.0",
    grpc_port: int = 9876,
    web_port: int = 9090,
    advertise_host: str | None = None,
    cors_allow_origin: list[str] | None = None,
    memory_limit: str = "512MiB",
    newest_first: bool = False,
    save: str | Path | None = None,
) -> ViewerAddress:
    """Serve ``rec`` to browsers (and also write it to ``save`` if given); returns the addresses."""
    host = advertise_host or default_host()
    origins = sorted({f"http://{h}:*" for h in (host, "localhost", "127.0.0.1")} | set(cors_allow_origin or []))
    sinks: list[rr.GrpcServerSink | rr.FileSink] = [
        rr.GrpcServerSink(
            bind, grpc_port, server_memory_limit=memory_limit, newest_first=newest_first, cors_allow_origin=origins
        )
    ]
    if save is not None:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(save)))
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    local = "127.0.0.1" if bind in ("0.0.0.0", "::", "127.0.0.1") else bind
    rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=grpc_uri(local, grpc_port))
    return ViewerAddress(
        url=viewer_url(host, web_port, grpc_port),
        grpc=grpc_uri(host, grpc_port),
        local_url=viewer_url(local, web_port, grpc_port),
    )


def save_to(rec: rr.RecordingStream, path: str | Path, blueprint: rrb.Blueprint) -> None:
    """Write ``rec`` to an ``.rrd`` file (only what is logged after this call)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    rec.save(str(path), default_blueprint=blueprint)


def close(rec: rr.RecordingStream, timeout_s: float | None = None) -> None:
    """Flush to the sinks (waiting at most ``timeout_s``: a stalled browser must not hold up a stop) and close
    them (an ``.rrd`` gets its footer)."""
    if timeout_s is None:
        rec.flush()
    else:
        rec.flush(timeout_sec=timeout_s)
    rec.disconnect()
