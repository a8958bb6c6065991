"""In-process zenoh harness for tests: a router session on a free port and services run as asyncio tasks."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Iterator
from typing import Any

import zenoh

from common.config import ServiceConfig, ZenohConfig
from common.service import Runtime, ServiceMain, zenoh_config


def router_config(port: int) -> ZenohConfig:
    return ZenohConfig(mode="router", connect=[], listen=[f"tcp/127.0.0.1:{port}"])


def client_config(port: int) -> ZenohConfig:
    return ZenohConfig(mode="client", connect=[f"tcp/127.0.0.1:{port}"])


@contextlib.contextmanager
def router(port: int) -> Iterator[zenoh.Session]:
    """A zenoh session in router mode (stands in for zenohd)."""
    s = zenoh.open(zenoh_config(router_config(port)))
    try:
        yield s
    finally:
        s.close()


@contextlib.contextmanager
def client(port: int) -> Iterator[zenoh.Session]:
    s = zenoh.open(zenoh_config(client_config(port)))
    try:
        yield s
    finally:
        s.close()


@contextlib.asynccontextmanager
async def running(
    name: str, cfg: ServiceConfig, main: ServiceMain[Any], *, clock_master: bool = False, live: bool = True
) -> AsyncIterator[Runtime]:
    """Run ``main(rt, cfg)`` as a task on the current loop with its own client session; cancel on exit.

    The service's exceptions are re-raised on exit so tests see them.
    """
    session = await asyncio.to_thread(zenoh.open, zenoh_config(cfg.zenoh))
    rt = Runtime(name, cfg, session, asyncio.get_running_loop(), clock_master=clock_master)
    if live:
        rt.declare_live()
    task = asyncio.create_task(main(rt, cfg))
    try:
        yield rt
    finally:
        failed = task.done() and not task.cancelled() and task.exception() is not None
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task
        rt.close()
        session.close()
        if failed:
            raise task.exception()  # type: ignore[misc]


async def wait_for(predicate: Any, timeout: float = 5.0, interval: float = 0.01) -> None:
    """Poll ``predicate()`` until true (for conditions driven by other processes; not for timing)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not predicate():
        if loop.time() > deadline:
            raise TimeoutError(f"condition not met within {timeout} s")
        await asyncio.sleep(interval)
