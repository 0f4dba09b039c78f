"""The output loop: the newest pose -> calibration -> safety -> back-end, at most at its rate.

It runs apart from input and drawing (its own thread), sends whatever pose is newest at each tick,
and measures its own timing. While poses keep coming (a pen performing), the ticks follow them: a
tick that finds no pose newer than ``FRESH`` waits for the next one and goes out as it arrives,
so a pose reaches the wire within a fraction of a millisecond of its input instead of up to a
period later. It waits only when the next pose is due within half a period (by the input's own
interval, measured as poses come): input as fast as the puppet's rate or faster locks the ticks
to its arrivals after one longer period, and input that will not come in time never holds a
tick back (a 50 Hz show playing to a 50 Hz puppet runs at 50 Hz, each pose sent as it comes or
at most a period old). Ticks are never closer than one period (the safety layer's limits are
per period), so the rate stays between 2/3 and 1 times the puppet's; with no input arriving
the loop ticks on its period. Every back-end is paced this way (none needs its commands at
exact intervals: PCA9685 boards make their own pulses, Feetech servos and the link's firmware
slew to each goal themselves) but a ``steady`` one: a DMX stream (sACN, Art-Net) is a refresh
at a fixed rate, so its ticks keep to the period and take the newest pose there is. A pose that
comes while the loop waits for it (from its due time on) is written by its sender's thread, at
once (no thread to wake, no interpreter's lock to wait for: the loop does not spin while poses
come); the loop does what follows the write (``after_write``: a Feetech heartbeat that waits
for its answer, the link's STATUS request), events and telemetry, never in a pose's way.

Every path out of it leaves the puppet safe: ``stop()``, an error from the back-end, and
interpreter exit all end in the back-end's safe state (PWM outputs full-off, bus servos torque
off); input that stops arriving for ``input_timeout`` seconds sends the channels to their rest
positions, slowly.
"""

from __future__ import annotations

import atexit
import contextlib
import sys
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from penpuppet.puppet.backend import Backend
from penpuppet.puppet.errors import OutputError, OutputLost
from penpuppet.puppet.figures import Figures, Value, shown_order, values_of
from penpuppet.puppet.model import Puppet
from penpuppet.puppet.pacing import Signal, realtime
from penpuppet.puppet.safety import Safety
from penpuppet.rig import Rig
from penpuppet.rig.pose import Pose

FRESH = 0.0005  # s: a pose this new when a tick is due goes out at once
WAIT_FRACTION = 0.5  # of a period: how long a due tick waits for a pose still coming
INTERVAL_GAIN = 0.2  # how fast the estimate of the input's interval follows it
SPIN = 0.001  # s: the last of a wait spent awake, so a busy machine's wake-up is not late
STEADY_SPIN = 0.002  # s: the same for a steady loop (a busy machine's wake-up: up to 1.7 ms late)
RECONNECT_S = 0.5  # between attempts to reopen a lost output
STALL_PERIODS = 2.5  # a frame this late: the device has stood still since the last one


def _to_stderr(line: str) -> None:
    """One line on stderr; on a terminal over the live status line (cleared first, and drawn
    again at its next update), never glued to its end."""
    try:
        start = "\r\x1b[K" if sys.stderr.isatty() else ""
    except ValueError:  # stderr closed
        return
    print(f"{start}penpuppet: {line}", file=sys.stderr, flush=True)


class OutputStopped(OutputError, RuntimeError):
    """A pose offered to an output that has stopped (its safe state)."""


class PuppetOutput:
    def __init__(
        self,
        rig: Rig,
        puppet: Puppet,
        backend: Backend,
        *,
        rate_hz: float | None = None,
        input_timeout: float = 1.0,
        telemetry_every: int = 50,
        clock: Callable[[], float] = time.monotonic,
        threaded: bool = True,
        report: Callable[[str], None] | None = None,
        steady: bool = False,
    ) -> None:
        """``steady``: tick on the period alone, never waiting for a pose on its way."""
        self.report = report or _to_stderr  # one line for each thing the puppeteer must know
        self.reported: list[str] = []
        self.telemetry_every = telemetry_every  # frames between reads, where the device can
        self.telemetry: dict[int, dict[str, float]] = {}
        self.telemetry_missed = 0
        self.rig, self.puppet, self.backend = rig, puppet, backend
        self.rate = rate_hz or puppet.rate_hz
        self.period = 1.0 / self.rate
        self.input_timeout = input_timeout
        self.steady = steady
        self._clock = clock
        self._index = puppet.drive_index(rig)
        self.safety = Safety.for_puppet(puppet, self.period, unit=backend.unit)
        self._latest: Pose | None = None
        self._latest_at = 0.0
        self._interval = self.period  # the input's time between poses, as it comes
        self.frames = 0
        self.errors = 0
        self.rejected = 0
        self.error: str | None = None
        self.stopped = False
        self.last_command: np.ndarray | None = None
        self.lost_since: float | None = None  # the output is lost (vanished, frozen, reset)
        self.lost_reason: str | None = None
        self.losses = 0
        self.recoveries = 0
        self.lost: str | None = None  # set at stop: the output was lost and never came back
        self._retry_at = 0.0
        self._periods: deque[float] = deque(maxlen=1000)
        self._late: deque[float] = deque(maxlen=1000)  # a tick's start after it was due
        self._latency: deque[float] = deque(maxlen=1000)  # a fresh pose's input to its write
        self.sends: deque[tuple[float, float]] = deque(maxlen=1000)  # (input, handed to write)
        self._sent_at: float | None = None  # the input time of the pose last written
        self._fresh = Signal()  # a pose came since the last tick
        # The loop waiting for the next pose lets its sender write the frame itself (no thread
        # to wake, no interpreter's lock to wait for): the loop then does what follows it
        self._awaiting = False  # the loop waits for a pose (set and taken under _claim)
        self._earliest = 0.0  # from when a sender may write the frame (its due time)
        self._claim = threading.Lock()
        self._framed = Signal()  # the sender's frame is written (or failed)
        self._sender_tick: float | None = None  # when the sender's frame began
        self._sender_failed: str | None = None
        self._after_write = getattr(backend, "after_write", None)  # its follow-up to a write
        self._wrote = False  # a frame went out, its follow-up not yet done
        self._last_tick: float | None = None
        self.realtime = False  # the loop's thread runs with real-time priority
        self._lock = threading.Lock()
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None
        self._threaded = threaded
        self._started = False

    # -- life cycle ------------------------------------------------------------------------------

    def start(self) -> PuppetOutput:
        self.backend.open()
        present = self.backend.read_present() if self.backend.can_read else None
        if present is not None and self.backend.present_is_hint:
            present = np.where(  # a hint outside the range is no hint: the rest position
                (present >= self.safety.lo) & (present <= self.safety.hi), present, np.nan
            )
        self.last_command = self.safety.start(present)
        self._started = True
        self._report_events()
        atexit.register(self.stop)
        if self._threaded:
            self._thread = threading.Thread(target=self._run, name="penpuppet-output", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Halt at once and leave the puppet in the back-end's safe state."""
        if self.stopped:
            return
        self.stopped = True
        if self.lost_since is not None:
            self.lost = self.lost_reason
        safed = self.backend.safe_state  # channels it took out of the run
        if safed:
            why = "; ".join(
                f"servo {i} ({what}) was put in its safe state" for i, what in safed.items()
            )
            self.lost = f"{self.lost}; {why}" if self.lost else f"{self.backend.name}: {why}"
        self._halt.set()
        self._fresh.set()  # a tick waiting for input: on, to its end
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        with self._lock:
            try:
                if self._started and self.lost_since is None:
                    self.backend.stop()
            except Exception as e:
                self.error = self.error or f"stop failed: {e}"
            finally:
                with contextlib.suppress(Exception):
                    self.backend.close()
        atexit.unregister(self.stop)

    close = stop

    # -- input -------------------------------------------------------------------------------

    def send(self, pose: Pose, now: float | None = None) -> None:
        """Offer the newest pose; the loop sends it at its next tick. ``now`` is when its input
        arrived (a tablet's report), by this output's clock; by default, now."""
        if self.stopped:
            raise OutputStopped(
                f"the {self.backend.name} output is stopped"
                + (f": {self.error}" if self.error else "")
            )
        if not pose.is_finite():
            self.rejected += 1
            return
        at = self._clock() if now is None else now
        gap = at - self._latest_at
        if self._latest is not None and 0.0 < gap < 4 * self.period:
            self._interval += INTERVAL_GAIN * (gap - self._interval)
        self._latest = pose
        self._latest_at = at
        due = self._awaiting and self._clock() >= self._earliest
        if due and self._thread is not None and self.lost_since is None:  # (lost: the loop
            # reconnects, which waits)
            with self._claim:
                mine, self._awaiting = self._awaiting, False
            if mine:
                return self._send_frame()
        self._fresh.set()

    def _send_frame(self) -> None:
        """The frame the loop waited for, written from the sender's thread, at once (its time
        due: at least a period after the last, or the loop would not be waiting)."""
        try:
            if self.stopped:
                return
            self._sender_tick = started = self._clock()
            self._frame(started)
        except Exception as e:
            self._sender_failed = f"{type(e).__name__}: {e}"
        finally:
            self._framed.set()
            self._fresh.set()  # the loop: on, to what follows the frame

    # -- the loop --------------------------------------------------------------------------------

    def tick(self, now: float | None = None) -> np.ndarray:
        """One frame: what the loop sends at each period (the tests call it directly)."""
        now = self._clock() if now is None else now
        command = self._frame(now)
        self._after_frame(now)
        return command

    def _frame(self, now: float) -> np.ndarray:
        """The newest pose (or the hold, or rest) through safety to the device: what a pose
        waits for."""
        self._fresh.clear()
        pose, pose_at = self._latest, self._latest_at
        if pose is None and self.steady:  # a DMX stream before its first pose: nothing sent
            return self.safety.position.copy()  # (a chase not yet locked; the node holds)
        if pose is None:
            target = self.safety.position.copy()  # nothing yet: hold where it stands
        elif now - self._latest_at > self.input_timeout:
            target = self.safety.rest.copy()  # the input is lost: go to rest, slowly
        else:
            target = self.puppet.units_for(self.rig, pose, self._index)
        if self.lost_since is not None and not self._reconnect(now):
            return self.safety.position.copy()  # lost: nothing reaches the puppet
        if self._last_tick is not None and now - self._last_tick > STALL_PERIODS * self.period:
            # the loop stalled (the host busy, asleep, suspended): the device has stood still
            # at the last command meanwhile (the link's failsafe may have relaxed it), so it
            # moves off from standing, not at the speed it had
            self.safety.velocity[:] = 0.0
        command = self.safety.step(target)
        try:
            with self._lock:
                if self._halt.is_set():  # stopped meanwhile (a sender's frame racing stop())
                    return command
                handed = self._clock()
                self.backend.write(command)
        except (OutputLost, OSError) as e:
            self._lose(now, str(e))
            return command
        if pose is not None and pose_at != self._sent_at:
            self._latency.append(handed - pose_at)
            self.sends.append((pose_at, handed))
            self._sent_at = pose_at
        self.last_command = command
        self.frames += 1
        self._wrote = True
        if self._last_tick is not None:
            self._periods.append(now - self._last_tick)
        self._last_tick = now
        return command

    def _after_frame(self, now: float) -> None:
        """What follows a frame written, in the loop's thread: the back-end's follow-up (a
        heartbeat that waits for its answer), its events, telemetry at its interval."""
        if not self._wrote:
            return
        self._wrote = False
        try:
            if self._after_write is not None:
                with self._lock:
                    self._after_write()
        except (OutputLost, OSError) as e:
            self._lose(now, str(e))
            return
        self._report_events()
        if self.telemetry_every and self.frames % self.telemetry_every == 0:
            try:
                with self._lock:
                    self.telemetry = self.backend.telemetry()
            except OutputLost as e:
                self._lose(now, str(e))
            except OutputError:  # a reply lost on the bus: telemetry waits, motion goes on
                self.telemetry_missed += 1
            self._report_events()

    def _run(self) -> None:
        self.realtime = realtime()
        due = self._clock()
        while not self._halt.is_set():
            sender, self._sender_tick = self._sender_tick, None
            started = self._clock() if sender is None else sender
            self._late.append(0.0 if sender is not None else max(0.0, started - due))
            try:
                if self._sender_failed is not None:
                    raise OutputError(self._sender_failed)
                if sender is None:
                    self.tick(started)
                else:  # the sender wrote the frame: what follows it is the loop's
                    self._after_frame(started)
            except Exception as e:
                self.errors += 1
                self.error = self._sender_failed or f"{type(e).__name__}: {e}"
                self.stop()
                return
            due = max(started + self.period, due + self.period)
            delay = due - self._clock()
            if delay > 0 and not self.steady and self._flowing():
                if self._sleep_to(due):
                    continue  # a pose came from its due time on: its sender wrote it
            elif delay > 0:
                self._wait_until(due, delay)
            else:
                due = self._clock()  # behind: on from now, never two ticks close together
            if not self.steady:  # a DMX refresh: on the period, never waiting for a pose
                due = self._await_input(due)

    def _flowing(self) -> bool:
        """Poses are coming (the last within two periods)."""
        return self._latest is not None and self._clock() - self._latest_at <= 2 * self.period

    def _sleep_to(self, due: float) -> bool:
        """Sleep to ``due`` while poses come, no spin at its end (it would hold the lock the
        pen's thread needs just then): a pose from ``due`` on is written by its sender."""
        self._offer(due)
        self._halt.wait(max(0.0, due - self._clock()))
        return self._taken()

    def _offer(self, due: float) -> None:
        """From ``due`` on, a pose's sender may write the frame itself."""
        self._earliest = due
        self._framed.clear()
        with self._claim:
            self._awaiting = True

    def _taken(self) -> bool:
        """The offer withdrawn; whether a sender took it (then its frame is out on return)."""
        with self._claim:
            claimed, self._awaiting = not self._awaiting, False
        while claimed and not self._framed.wait(0.1) and not self._halt.is_set():
            pass
        return claimed

    def _wait_until(self, due: float, delay: float) -> None:
        """Sleep to just before ``due``, then stay awake to it (letting other threads run)."""
        spin = STEADY_SPIN if self.steady else SPIN
        if delay > spin and self._halt.wait(delay - spin):
            return
        while self._clock() < due and not self._halt.is_set():
            time.sleep(0)

    def _await_input(self, due: float) -> float:
        """When poses are coming but none is new, wait a little for the next: the time to tick.
        A wait that the next pose, by the input's interval, would not end is not begun."""
        now = self._clock()
        if self._latest is None or now - self._latest_at > 2 * self.period:
            return due  # no input coming: tick on the period
        if self._fresh.is_set() and now - self._latest_at <= FRESH:
            return due
        window = self.period * WAIT_FRACTION
        if self._latest_at + self._interval - now > window:
            return due  # the next pose comes too late to wait for: tick with what there is
        fresh = self._fresh.is_set()
        self._fresh.clear()
        self._offer(due)
        came = self._fresh.wait(window)
        if self._taken():  # its sender wrote the frame
            return due
        if came:
            return self._clock()
        if fresh:
            self._fresh.set()  # the unsent pose is still unsent
        return due

    # -- a lost output -------------------------------------------------------------------------

    def _lose(self, now: float, reason: str) -> None:
        """The device vanished, froze or reset: say so once, leave it as safe as it can be
        left, and try to reconnect from the next tick on."""
        self.lost_since, self.lost_reason = now, reason
        self.losses += 1
        self._retry_at = now + RECONNECT_S
        self._say(f"{self.backend.name}: output lost: {reason}; reconnecting")
        with self._lock:
            with contextlib.suppress(Exception):
                self.backend.stop()
            with contextlib.suppress(Exception):
                self.backend.close()

    def _reconnect(self, now: float) -> bool:
        if now < self._retry_at:
            return False
        self._retry_at = now + RECONNECT_S
        try:
            with self._lock:
                self.backend.open()
                present = self.backend.read_present() if self.backend.can_read else None
        except (OutputError, OSError):
            with contextlib.suppress(Exception):
                self.backend.close()
            return False
        if present is None:
            present = self.last_command  # where the last command left it
        elif self.backend.present_is_hint:
            # a board's last pulse, where in range: a frame cut off by the loss may have set
            # some outputs and not others, so the last command is not where they all stand
            s = self.safety
            hint = np.isfinite(present) & (present >= s.lo) & (present <= s.hi)
            assert self.last_command is not None  # set by start(), which every loss follows
            present = np.where(hint, present, self.last_command)
        self.safety.start(present)  # standing still, softly, as at the start
        assert self.lost_since is not None
        self._say(
            f"{self.backend.name}: reconnected after {now - self.lost_since:.1f} s "
            f"({self.lost_reason})"
        )
        self.lost_since = None
        self.recoveries += 1
        self._report_events()
        return True

    def _say(self, line: str) -> None:
        self.reported.append(line)
        self.report(line)

    def _report_events(self) -> None:
        events = self.backend.events
        while events:
            self._say(f"{self.backend.name}: {events.pop(0)}")

    # -- status -------------------------------------------------------------------------------

    def period_error_p99_ms(self) -> float:
        """How late ticks start after they are due (the loop's own jitter: a tick held for a
        pose on its way is due when the pose comes); ticks called by hand: the periods' error."""
        if self._late:
            return float(np.percentile(np.array(self._late) * 1000.0, 99))
        if not self._periods:
            return 0.0
        err = np.abs(np.array(self._periods) - self.period) * 1000.0
        return float(np.percentile(err, 99))

    def latency_p99_ms(self) -> float | None:
        """From a pose's input (``send``'s ``now``) to its command handed to the back-end."""
        if not self._latency:
            return None
        return float(np.percentile(np.array(self._latency) * 1000.0, 99))

    def figures(self) -> Figures:
        """Its figures (``puppet/figures.py``): the frames, their rate and timing, the channels
        as last commanded (in degrees), the back-end's readings, and every fault."""
        state = "stopped" if self.stopped else ("soft start" if self.safety.soft else "running")
        faults = []
        if self.error:
            faults.append(f"error: {self.error}")
        if self.lost_since is not None:
            faults.append(f"lost: {self.lost_reason}")
        if self.recoveries:
            faults.append(f"recovered {self.recoveries}x")
        if self.rejected:
            faults.append(f"{self.rejected} poses refused (not finite)")
        if self.telemetry_missed:
            faults.append(f"telemetry missed {self.telemetry_missed}x")
        faults += self.backend.faults()
        values: tuple[Value, ...] = ()
        if self.last_command is not None:
            ch = self.puppet.channels
            drives = [c.drive for c in ch]
            shown = [c.to_drive(u) for c, u in zip(ch, self.last_command.tolist(), strict=True)]
            values = values_of(drives, shown, shown_order(self.rig, drives))
        return Figures(
            name=self.backend.name,
            state=state,
            frames=self.frames,
            rate_hz=1.0 / float(np.mean(self._periods)) if self._periods else 0.0,
            period_error_p99_ms=self.period_error_p99_ms(),
            channels=len(self.puppet.channels),
            values=values,
            readings=tuple(self.backend.readings()),
            faults=tuple(faults),
        )
