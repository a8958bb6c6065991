"""Clocks: wall ticker schedule and overruns; lockstep ticker acks every tick, works only on due ticks."""

from __future__ import annotations

import asyncio

import pytest

from common.clock import LockstepClock, WallClock, wait_set
from common.errors import TopicTimeout
from common.schemas import Clock as ClockMsg


async def test_lockstep_ticker_yields_due_ticks_and_acks_each_tick_after_work() -> None:
    acked: list[int] = []
    clock = LockstepClock(ack=lambda m: acked.append(m.step), timeout_s=1.0)
    ticker = clock.ticker(30_000_000)  # every 3rd 10 ms tick
    for k in range(11):  # step 0 is the handshake, then steps 1..10 at 0..90 ms
        clock.on_clock(ClockMsg(t_ns=max(0, k - 1) * 10_000_000, step=k))
    got = []
    for _ in range(4):
        tick = await ticker.__anext__()
        got.append(tick.t_ns)
        # the due tick is not acknowledged until the loop body is done
        assert clock.now_ns() not in [(a - 1) * 10_000_000 for a in acked if a]
    assert got == [0, 30_000_000, 60_000_000, 90_000_000]
    assert acked == list(range(10))  # step 10 is still being worked on
    ticker.close()
    assert acked == list(range(11))


async def test_lockstep_duplicate_ticks_are_reacked_not_reprocessed() -> None:
    acked: list[int] = []
    clock = LockstepClock(ack=lambda m: acked.append(m.step), timeout_s=1.0)
    ticker = clock.ticker(10_000_000)
    clock.on_clock(ClockMsg(t_ns=0, step=0))  # handshake
    clock.on_clock(ClockMsg(t_ns=0, step=1))
    await ticker.__anext__()
    clock.on_clock(ClockMsg(t_ns=0, step=1))  # re-published while the work is pending: ignored
    ticker.close()
    clock.on_clock(ClockMsg(t_ns=0, step=1))  # re-published after the ack: acknowledged again
    assert acked == [0, 1, 1]


async def test_lockstep_waits_for_inputs_named_in_seqs() -> None:
    seen: list[dict[str, int]] = []

    async def catch_up(seqs: dict[str, int]) -> None:
        seen.append(seqs)

    clock = LockstepClock(catch_up=catch_up, timeout_s=1.0)
    t = clock.ticker(10_000_000)
    clock.on_clock(ClockMsg(t_ns=0, step=0, seqs={"k": 3}))
    clock.on_clock(ClockMsg(t_ns=0, step=1, seqs={"k": 4}))
    await t.__anext__()
    assert seen == [{"k": 3}, {"k": 4}]


async def test_lockstep_first_clock_is_a_handshake_acked_without_a_tick() -> None:
    """Every participant subscribes before its ticker runs: once the master has all acks of the first Clock,
    whatever anyone publishes in the next tick reaches everyone (nothing is published during the handshake)."""
    acked: list[int] = []
    clock = LockstepClock(ack=lambda m: acked.append(m.step), timeout_s=0.05)
    ticker = clock.ticker(10_000_000)
    clock.on_clock(ClockMsg(t_ns=1_000_000_000, step=0))
    with pytest.raises(TopicTimeout):
        await ticker.__anext__()
    assert acked == [0]
    clock.on_clock(ClockMsg(t_ns=1_010_000_000, step=1))
    tick = await ticker.__anext__()
    assert tick.t_ns == 1_010_000_000 and tick.index == 0 and acked == [0]


async def test_lockstep_times_out_without_ticks() -> None:
    clock = LockstepClock(timeout_s=0.05, startup_timeout_s=0.05)
    with pytest.raises(TopicTimeout, match="no lockstep clock tick"):
        await clock.ticker(10_000_000).__anext__()


async def test_wall_ticker_keeps_absolute_schedule_and_counts_overruns() -> None:
    now = [0]
    clock = WallClock(now=lambda: now[0])

    async def fake_sleep_until(t: int) -> None:
        now[0] = max(now[0], t)

    clock.sleep_until = fake_sleep_until  # type: ignore[method-assign]
    ticker = clock.ticker(10)
    ticks = [await ticker.__anext__() for _ in range(3)]
    assert [t.t_ns for t in ticks] == [10, 20, 30]
    now[0] = 75  # the loop body took long: 30 -> 75 is > one period late for 40
    tick = await ticker.__anext__()
    assert tick.overrun and ticker.overruns == 1
    assert (await ticker.__anext__()).t_ns == 80  # skipped ahead, no burst


async def test_wall_ticker_yields_to_the_loop_even_when_every_tick_overruns() -> None:
    """A loop body longer than the period (a loaded host): each tick still lets the event loop run the callbacks
    that are ready (a signal handler, a message delivered from zenoh's thread) before the next tick."""
    now = [0]
    clock = WallClock(now=lambda: now[0])
    ran: list[int] = []
    loop = asyncio.get_running_loop()
    ticker = clock.ticker(10)
    for _ in range(5):
        tick = await ticker.__anext__()
        loop.call_soon(ran.append, tick.index)  # becomes ready during this tick's (synchronous) body
        now[0] += 25  # the body takes 2.5 periods: the next tick is already due
    await ticker.__anext__()
    assert ran == [0, 1, 2, 3, 4]


async def test_wall_clock_sleep_is_real() -> None:
    c = WallClock()
    t0 = c.now_ns()
    await c.sleep_until(t0 + 5_000_000)
    assert c.now_ns() - t0 >= 5_000_000
    await asyncio.sleep(0)


async def test_lockstep_timeout_counts_the_masters_silence_not_the_steps() -> None:
    """A master that re-publishes its tick while it waits for another participant keeps everyone alive."""
    clock = LockstepClock(timeout_s=0.2)
    ticker = clock.ticker(10_000_000)
    clock.on_clock(ClockMsg(t_ns=0, step=0))  # the handshake, acked at once

    async def master() -> None:
        for _ in range(6):  # 0.6 s of re-publishing step 0, three timeouts long
            await asyncio.sleep(0.1)
            clock.on_clock(ClockMsg(t_ns=0, step=0))
        clock.on_clock(ClockMsg(t_ns=10_000_000, step=1))

    task = asyncio.create_task(master())
    tick = await ticker.__anext__()
    assert tick.t_ns == 10_000_000
    await task
    with pytest.raises(TopicTimeout, match=r"no lockstep clock tick for 0\.2 s"):
        await ticker.__anext__()  # and real silence still times out


async def test_lockstep_first_tick_may_take_the_startup_timeout() -> None:
    """Before the first tick the master may still be building its model: a participant waits the startup
    timeout for it, then the normal one."""
    clock = LockstepClock(timeout_s=0.05, startup_timeout_s=0.4)
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    with pytest.raises(TopicTimeout, match=r"0\.4 s"):
        await clock.next_msg()
    assert loop.time() - t0 >= 0.39
    clock.on_clock(ClockMsg(t_ns=1, step=0))
    await clock.next_msg()
    t0 = loop.time()
    with pytest.raises(TopicTimeout, match=r"0\.05 s"):
        await clock.next_msg()
    assert loop.time() - t0 < 0.35


async def test_wait_set_returns_when_set_or_after_the_timeout_and_leaves_no_timer() -> None:
    loop = asyncio.get_running_loop()
    ev = asyncio.Event()
    t0 = loop.time()
    await wait_set(ev, 0.05)  # nobody sets it: back after the timeout, the event set by the timer
    assert loop.time() - t0 >= 0.04
    ev.clear()
    loop.call_later(0.01, ev.set)
    t0 = loop.time()
    await wait_set(ev, 5.0)
    assert ev.is_set() and loop.time() - t0 < 1.0
    ev.clear()
    task = asyncio.ensure_future(wait_set(ev, 0.05))
    await asyncio.sleep(0)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    await asyncio.sleep(0.1)
    assert not ev.is_set()  # the cancelled wait's timer was cancelled with it
