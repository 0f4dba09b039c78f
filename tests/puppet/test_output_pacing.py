"""The output loop follows its input: a fresh pose goes out as it arrives, never sooner than a
period after the last command (the safety layer's limits are per period)."""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from conftest import wait_for
from penpuppet.puppet import default_puppet
from penpuppet.puppet.output import FRESH, OutputStopped, PuppetOutput
from penpuppet.rig import load_rig

RIG = load_rig("child")


class Stamped:
    """A back-end that notes when each command was written."""

    name = "stamped"
    can_read = False
    unit = 0.0
    present_is_hint = False

    def __init__(self) -> None:
        self.times: list[float] = []
        self.events: list[str] = []
        self.safe_state: dict[int, str] = {}

    def open(self) -> None: ...
    def read_present(self) -> np.ndarray | None:
        return None

    def write(self, units: np.ndarray) -> None:
        self.times.append(time.monotonic())

    def stop(self) -> None: ...
    def close(self) -> None: ...
    def telemetry(self) -> dict[int, dict[str, float]]:
        return {}

    def faults(self) -> list[str]:
        return []

    def readings(self) -> list[str]:
        return []


def output(backend: Stamped, rate: float = 50.0, threaded: bool = True) -> PuppetOutput:
    puppet = default_puppet(RIG, "link")
    return PuppetOutput(
        RIG, puppet, backend, rate_hz=rate, threaded=threaded, report=lambda s: None
    )


def test_commands_are_never_closer_than_a_period_while_input_paces_them() -> None:
    backend = Stamped()
    out = output(backend).start()
    stop = threading.Event()

    def pen() -> None:  # a 230 Hz tablet: no whole number of reports a period
        while not stop.is_set():
            out.send(RIG.rest)
            time.sleep(1 / 230)

    feeder = threading.Thread(target=pen)
    feeder.start()
    time.sleep(0.6)
    stop.set()
    feeder.join()
    out.stop()
    # the ticks, by the loop's own clock as each began (a write after it may be preempted on
    # a busy machine, so the writes' own times are not the loop's promise)
    gaps = np.array(out._periods)
    assert len(backend.times) > 10 and len(gaps) > 10
    assert gaps.min() >= 0.02 - 1e-4  # the period, less the clock's resolution
    assert out.latency_p99_ms() is not None


@contextlib.contextmanager
def arriving(out: PuppetOutput) -> Iterator[None]:
    """The next pose comes while the loop waits for it (sent as its wait begins: no timer
    that a busy machine could make late)."""
    wait = out._fresh.wait

    def send_then_wait(timeout: float | None = None) -> bool:
        out.send(RIG.rest, out._clock())
        return wait(timeout)

    out._fresh.wait = send_then_wait  # type: ignore[method-assign]
    try:
        yield
    finally:
        out._fresh.wait = wait  # type: ignore[method-assign]


def test_a_due_tick_waits_for_a_pose_on_its_way_and_goes_when_it_comes() -> None:
    now = [100.0]
    out = output(Stamped(), threaded=False)
    out._clock = lambda: now[0]
    assert out._await_input(100.0) == 100.0  # nothing sent yet: on the period
    for i in range(20):  # a 200 Hz tablet: the next report is never far
        out.send(RIG.rest, 100.0 - (20 - i) * 0.005)
    out.send(RIG.rest)
    assert abs(out._interval - 0.005) < 1e-3
    assert out._await_input(100.0) == 100.0  # as fresh as can be: at once
    now[0] = 100.0 + 2 * FRESH  # the last pose is a little old: wait for the next
    with arriving(out):
        assert out._await_input(100.0) == now[0]  # it came: the tick goes with it
    now[0] = 100.0 + 10 * FRESH  # none comes within half a period: on the period
    assert out._await_input(100.0) == 100.0
    now[0] = 101.0  # the input stopped long ago: no waiting (a wait would clear the flag)
    out._fresh.set()
    assert out._await_input(101.0) == 101.0 and out._fresh.is_set()


def test_input_at_the_puppets_rate_is_not_waited_for_when_it_came_just_before() -> None:
    """A 50 Hz show to a 50 Hz puppet: a pose that came 1 ms before the tick goes at once (the
    next is 19 ms away), so the rate stays the puppet's rather than dropping to 2/3 of it."""
    now = [100.0]
    out = output(Stamped(), threaded=False)
    out._clock = lambda: now[0]
    for i in range(10):
        out.send(RIG.rest, 100.0 - (10 - i) * 0.02)
    out.send(RIG.rest, 99.999)
    assert abs(out._interval - 0.02) < 1e-3
    assert out._await_input(100.0) == 100.0 and out._fresh.is_set()  # at once, still unsent
    now[0] = 100.0 + 0.012  # 13 ms old at its due time: the next comes in 7 ms, worth a wait
    with arriving(out):
        assert out._await_input(100.012) == now[0]


def test_a_show_at_the_puppets_rate_plays_at_that_rate() -> None:
    backend = Stamped()
    out = output(backend).start()
    start = time.monotonic()
    for i in range(1, 31):  # a feeder at exactly the puppet's rate, as play is, each pose's
        time.sleep(max(0.0, start + i * 0.02 - time.monotonic()))  # input 2 ms before it came
        out.send(RIG.rest, time.monotonic() - 0.002)
    out.stop()
    gaps = np.diff(backend.times)
    # at 2/3 of the rate the 0.6 s would hold about 20 commands; at the rate about 30
    assert len(backend.times) >= 27, np.round(gaps * 1000, 1)


def test_latency_counts_each_pose_once_from_its_input() -> None:
    now = [10.0]
    out = output(Stamped(), threaded=False)
    out._clock = lambda: now[0]
    out.start()
    out.send(RIG.rest, 9.998)  # its report came 2 ms ago
    out.tick()
    out.tick()  # the same pose again: not a new latency
    assert out.latency_p99_ms() is not None
    assert abs(out.latency_p99_ms() - 2.0) < 1e-6 and len(out._latency) == 1
    out.stop()


def test_real_time_priority_is_given_back_after_the_block() -> None:
    from penpuppet.puppet.pacing import realtime_priority
    from penpuppet.puppet.sim.output import SimOutput
    from penpuppet.show.files import load_show
    from penpuppet.stage.play import play

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    with realtime_priority() as raised:
        inside = os.sched_getscheduler(0)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    if raised:  # permitted here (root, CAP_SYS_NICE, rtprio): it was real time inside
        assert inside == os.SCHED_FIFO
    show = load_show("walk")
    play(show, SimOutput(show.rig), t_to=0.05)  # real time: the feeder raised, then given back
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before


class Threads(Stamped):
    """A back-end that notes the thread each write and each follow-up ran in, in order."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[tuple[str, str]] = []

    def write(self, units: np.ndarray) -> None:
        super().write(units)
        self.calls.append(("write", threading.current_thread().name))

    def after_write(self) -> None:
        self.calls.append(("after", threading.current_thread().name))


def test_a_pose_the_loop_waits_for_is_written_by_its_sender_and_followed_up_by_the_loop() -> None:
    backend = Threads()
    out = output(backend).start()
    try:
        sent_by_me = False
        for _ in range(50):  # (each try a period at most: the loop waits for poses that come)
            out.send(RIG.rest)
            if not wait_for(lambda: out._awaiting and out._clock() >= out._earliest, 1.0):
                continue
            before = len(backend.calls)
            out.send(RIG.rest)  # comes while the loop waits for it
            mine = backend.calls[before:]
            if mine and mine[0] == ("write", threading.current_thread().name):
                sent_by_me = True
                break
        assert sent_by_me
        assert wait_for(lambda: len(backend.calls) > before + 1)
    finally:
        out.stop()
    # every write is followed up, in the loop's own thread, before the next write
    assert [c for c, _ in backend.calls[: len(backend.calls) // 2 * 2]] == [
        "write",
        "after",
    ] * (len(backend.calls) // 2)
    assert {t for c, t in backend.calls if c == "after"} == {"penpuppet-output"}
    gaps = np.array(out._periods)
    assert len(gaps) and gaps.min() >= 0.02 - 1e-4  # a sender's frame is a period after the last


class Breaks(Threads):
    """A back-end whose write fails in any thread but the loop's."""

    stopped = False

    def write(self, units: np.ndarray) -> None:
        super().write(units)
        if threading.current_thread().name != "penpuppet-output":
            raise RuntimeError("the bus caught fire")

    def stop(self) -> None:
        self.stopped = True


def test_a_sender_whose_frame_fails_leaves_the_output_stopped_and_safe() -> None:
    backend = Breaks()
    out = output(backend).start()
    try:
        for _ in range(50):
            out.send(RIG.rest)
            if wait_for(lambda: out._awaiting and out._clock() >= out._earliest, 1.0):
                out.send(RIG.rest)
            if wait_for(lambda: out.stopped, 0.2):
                break
        assert out.stopped and backend.stopped
        assert out.error == "RuntimeError: the bus caught fire" and out.errors == 1
        with pytest.raises(OutputStopped, match="caught fire"):
            out.send(RIG.rest)
    finally:
        out.stop()
