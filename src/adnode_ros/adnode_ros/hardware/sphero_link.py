"""The Bluetooth link to a Sphero BOLT through spherov2 (BLE via bleak), without ROS.

:class:`ToyAdapter` is the only code that calls spherov2's toy API: it wraps one toy object, a
``spherov2.toy.bolt.BOLT`` from :func:`find_bolt` or, in hardware-free tests, a fake with the
same methods (``__enter__``/``__exit__``, ``wake``, ``drive_with_heading``, ``LEDs`` and
``multi_led_control.set_leds``, ``set_compressed_frame_player_one_color``,
``draw_compressed_frame_player_fill``, ``get_battery_voltage``, ``get_battery_voltage_state``).

:class:`SpheroLink` owns the adapter in a worker thread, because every spherov2 call blocks
until the robot answers (up to 10 s when the link is gone): the caller hands it roll commands
(:meth:`SpheroLink.send`, newest wins) and never waits on Bluetooth. Faults:

* any exception from a toy call is a connection loss: the link tries a stop command (speed 0)
  on the old connection, closes it, and reconnects with exponential back-off (``toy_factory``
  is called again, i.e. a new scan), forever until :meth:`SpheroLink.close`; the first command
  on a new connection is a stop, and commands handed in while disconnected are dropped
  (counted), never replayed late;
* no exception leaves the worker thread: losses, failed reconnects and failing callbacks are
  reported through ``on_event(level, message)`` and :attr:`SpheroLink.counts`;
* :meth:`SpheroLink.close` sends a stop and disconnects.

The seam for fault tests is ``toy_factory`` (a callable returning a toy object, or raising as a
failed scan does) and the toy object's methods (raising as a dropped link does).
"""

from __future__ import annotations

import importlib
import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any

from spherov2.commands.drive import DriveFlags

from adnode_ros.hardware.sphero_commands import RollCommand

#: The BOLT's LED matrix is 8 x 8 pixels.
MATRIX_SIZE = 8
#: How long close() waits for the worker's last Bluetooth calls, s (spherov2 waits up to
#: 10 s for each answer).
CLOSE_TIMEOUT_S = 25.0


class SpheroConnectionError(RuntimeError):
    """No toy could be found or connected; one line that says why. ``permanent``: retrying
    cannot help (no Bluetooth stack on this machine)."""

    def __init__(self, message: str, permanent: bool = False) -> None:
        super().__init__(message)
        self.permanent = permanent


class LinkState(str, Enum):
    """Connection state of a :class:`SpheroLink`."""

    CONNECTING = "connecting"
    CONNECTED = "connected"
    RECONNECTING = "reconnecting"
    CLOSED = "closed"


@dataclass(frozen=True)
class LedPatch:
    """One filled rectangle on the LED matrix: pixels ``rect`` = (x1, y1, x2, y2) inclusive,
    0..7, in colour ``rgb`` = (r, g, b) 0..255."""

    rect: tuple[int, int, int, int]
    rgb: tuple[int, int, int]

    def __post_init__(self) -> None:
        x1, y1, x2, y2 = self.rect
        if not all(0 <= v < MATRIX_SIZE for v in self.rect) or x1 > x2 or y1 > y2:
            raise ValueError(f"LED patch rectangle {list(self.rect)} must be [x1, y1, x2, y2] "
                             f"with 0 <= x1 <= x2 <= {MATRIX_SIZE - 1} and the same for y")
        if not all(0 <= v <= 255 for v in self.rgb):
            raise ValueError(f"LED patch colour {list(self.rgb)} must be [r, g, b] in 0..255")


@dataclass(frozen=True)
class BatteryReading:
    """The battery as the BOLT reports it: ``voltage_v`` (V) and the firmware's voltage state
    (``UNKNOWN``, ``OK``, ``LOW``, ``CRITICAL``)."""

    voltage_v: float
    state: str


class ToyAdapter:
    """The spherov2 API boundary: every call the driver makes on a toy object."""

    def __init__(self, toy: Any) -> None:
        self.toy = toy

    @property
    def name(self) -> str:
        """The toy's Bluetooth name and address, e.g. ``SB-1A2B (C8:..)``."""
        return f"{getattr(self.toy, 'name', '?')} ({getattr(self.toy, 'address', '?')})"

    def open(self) -> None:
        """Connect (spherov2's context manager) and wake the robot."""
        self.toy.__enter__()
        try:
            self.toy.wake()
        except BaseException:
            self.close()
            raise

    def drive(self, command: RollCommand) -> None:
        """``drive_with_heading(speed, heading, flags)``: the reverse flag drives backwards
        while the robot keeps facing ``heading``."""
        flags = DriveFlags.BACKWARD if command.reverse else DriveFlags.FORWARD
        self.toy.drive_with_heading(command.speed, command.heading, flags)

    def show_patches(self, patches: tuple[LedPatch, ...]) -> None:
        """Front and back LEDs off, the matrix black, then each patch filled in its colour."""
        self.toy.multi_led_control.set_leds({led: 0 for led in self.toy.LEDs})
        self.toy.set_compressed_frame_player_one_color(0, 0, 0)
        for patch in patches:
            self.toy.draw_compressed_frame_player_fill(*patch.rect, *patch.rgb)

    def battery(self) -> BatteryReading:
        """Battery voltage (V) and voltage state."""
        voltage = float(self.toy.get_battery_voltage())
        state = self.toy.get_battery_voltage_state()
        return BatteryReading(voltage, str(getattr(state, "name", state)))

    def close(self) -> None:
        """Disconnect (leave spherov2's context manager)."""
        self.toy.__exit__(None, None, None)


def find_bolt(toy_name: str, scan_timeout_s: float) -> Any:
    """The Sphero BOLT named ``toy_name`` (empty: the first BOLT found) by a BLE scan of
    ``scan_timeout_s`` s; SpheroConnectionError with the reason in one line otherwise."""
    who = f"Sphero BOLT named {toy_name!r}" if toy_name else "Sphero BOLT"
    try:
        importlib.import_module("bleak")
    except ImportError as exc:
        raise SpheroConnectionError(f"cannot scan for a {who}: bleak is not installed "
                                    f"({exc})", permanent=True) from exc
    from spherov2 import scanner
    from spherov2.toy.bolt import BOLT
    try:
        return scanner.find_toy(toy_name=toy_name or None, toy_types=[BOLT],
                                timeout=scan_timeout_s)
    except scanner.ToyNotFoundError as exc:
        raise SpheroConnectionError(f"no {who} found in a {scan_timeout_s:g} s Bluetooth scan "
                                    "(is it awake, charged and in range?)") from exc
    except FileNotFoundError as exc:
        raise SpheroConnectionError(f"no {who} found: the Bluetooth scan needs the D-Bus "
                                    f"system bus and BlueZ ({exc})", permanent=True) from exc
    except Exception as exc:  # bleak: BleakError, BleakDBusError, OSError
        raise SpheroConnectionError(f"no {who} found: Bluetooth scan failed: "
                                    f"{type(exc).__name__}: {exc}") from exc


class BackOff:
    """Exponential back-off: ``initial_s``, doubling up to ``max_s``; :meth:`reset` after a
    success."""

    def __init__(self, initial_s: float, max_s: float) -> None:
        if not (initial_s > 0 and max_s >= initial_s and math.isfinite(max_s)):
            raise ValueError(f"back-off needs 0 < initial ({initial_s}) <= max ({max_s})")
        self.initial_s, self.max_s = initial_s, max_s
        self._next = initial_s

    def next_delay(self) -> float:
        """The delay before the next attempt, s; doubles the one after it."""
        delay = self._next
        self._next = min(2.0 * self._next, self.max_s)
        return delay

    def reset(self) -> None:
        """Back to ``initial_s``."""
        self._next = self.initial_s


def _quiet(callback: Callable[..., None], *args) -> Exception | None:
    """Call ``callback``; return (never raise) what it raised."""
    try:
        callback(*args)
    except Exception as exc:  # noqa: BLE001 - reported by the caller, never raised
        return exc
    return None


class SpheroLink:
    """A Sphero connection with a worker thread, stop on loss and reconnect (module doc).

    Args:
        toy_factory: returns a toy object (scan and construct), or raises.
        patches: the LED patches shown after every (re)connection.
        backoff: the reconnect back-off.
        battery_period_s: battery read-out period (wall s); it is also the heartbeat that
            notices a lost link while no commands come.
        on_sent: called in the worker with every command the robot accepted.
        on_battery: called in the worker with every battery reading.
        on_state: called in the worker (and by connect/close) with each new state and why.
        on_event: ``(level, message)`` for logs; level is ``info``, ``warn`` or ``error``.
    """

    def __init__(self, toy_factory: Callable[[], Any], patches: tuple[LedPatch, ...],
                 backoff: BackOff, battery_period_s: float,
                 on_sent: Callable[[RollCommand], None] = lambda c: None,
                 on_battery: Callable[[BatteryReading], None] = lambda b: None,
                 on_state: Callable[[LinkState, str], None] = lambda s, d: None,
                 on_event: Callable[[str, str], None] = lambda level, msg: None) -> None:
        if not battery_period_s > 0:
            raise ValueError(f"battery_period_s must be > 0, got {battery_period_s}")
        self.toy_factory = toy_factory
        self.patches = patches
        self.backoff = backoff
        self.battery_period_s = battery_period_s
        self.on_sent, self.on_battery = on_sent, on_battery
        self.on_state, self.on_event = on_state, on_event
        self.counts: Counter[str] = Counter()
        self.state = LinkState.CONNECTING
        self.toy_name = ""
        self.last_error = ""
        self._adapter: ToyAdapter | None = None
        self._last_sent: RollCommand | None = None
        self._pending: RollCommand | None = None
        self._closing = False
        self._stop_on_close: RollCommand | None = None
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        self._retry_at = 0.0
        self._battery_at = 0.0

    # -- caller side --------------------------------------------------------------------------
    def connect(self, attempts: int, stop: RollCommand) -> None:
        """Connect in the calling thread, trying ``attempts`` times with back-off, send
        ``stop`` and start the worker; SpheroConnectionError (one line) when every attempt
        failed."""
        for attempt in range(1, attempts + 1):
            try:
                self._adapter = self._open()
                break
            except Exception as exc:  # any failure is a failed attempt (re-raised at the end)
                self.counts["connect_failures"] += 1
                self.last_error = _one_line(exc)
                permanent = getattr(exc, "permanent", False)
                if attempt == attempts or permanent:
                    self._set_state(LinkState.CLOSED, self.last_error)
                    raise SpheroConnectionError(
                        self.last_error if attempt == 1 else
                        f"{self.last_error} (after {attempt} attempts)", permanent) from exc
                delay = self.backoff.next_delay()
                self._event("warn", f"connect attempt {attempt}/{attempts} failed: "
                              f"{self.last_error}; next in {delay:g} s")
                time.sleep(delay)
        self.backoff.reset()
        self._battery_at = time.monotonic()
        if self._send(stop):   # announced connected only once stopped
            self._set_state(LinkState.CONNECTED, self.toy_name)
        self._thread = threading.Thread(target=self._run, name="sphero_link", daemon=True)
        self._thread.start()

    def send(self, command: RollCommand) -> None:
        """Hand ``command`` to the worker (returns at once); a command not yet sent is
        replaced (counted as superseded)."""
        with self._cond:
            if self._closing:
                return
            if self._pending is not None:
                self.counts["superseded"] += 1
            self._pending = command
            self._cond.notify()

    def close(self, stop: RollCommand) -> None:
        """Send ``stop`` (when connected), disconnect and end the worker. Never raises."""
        with self._cond:
            self._closing = True
            self._stop_on_close = stop
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(CLOSE_TIMEOUT_S)
            if self._thread.is_alive():
                self._event("error", f"the Bluetooth worker is still busy after "
                              f"{CLOSE_TIMEOUT_S:g} s; leaving it")
                return
        elif self._adapter is not None:  # connected but the worker never started
            self._shutdown(stop)
        self._set_state(LinkState.CLOSED, "closed")

    @property
    def connected(self) -> bool:
        """True while a connection is open."""
        return self.state == LinkState.CONNECTED

    # -- worker -------------------------------------------------------------------------------
    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._closing and self._pending is None and self._wait_s() > 0:
                    self._cond.wait(self._wait_s())
                if self._closing:
                    stop = self._stop_on_close
                    break
                command, self._pending = self._pending, None
            try:
                self._work(command)
            except Exception as exc:  # noqa: BLE001 - report a bug, keep the thread
                self.counts["worker_errors"] += 1
                self._event("error", f"sphero link: unexpected {_one_line(exc)}")
        self._shutdown(stop)

    def _wait_s(self) -> float:
        due = self._retry_at if self._adapter is None else self._battery_at
        return max(0.0, due - time.monotonic())

    def _work(self, command: RollCommand | None) -> None:
        if self._adapter is None:
            if command is not None:
                self.counts["dropped_disconnected"] += 1
            if time.monotonic() >= self._retry_at:
                self._reconnect()
            return
        if command is not None:
            self._send(command)
        if self._adapter is not None and time.monotonic() >= self._battery_at:
            self._battery_at = time.monotonic() + self.battery_period_s
            try:
                reading = self._adapter.battery()
            except Exception as exc:  # noqa: BLE001 - any toy failure is a lost link
                self._lost(f"battery read failed: {_one_line(exc)}")
                return
            self._callback(self.on_battery, reading)

    def _send(self, command: RollCommand) -> bool:
        """Drive ``command``; False (and the link lost) when the toy call failed."""
        try:
            self._adapter.drive(command)
        except Exception as exc:  # noqa: BLE001 - any toy failure is a lost link
            self._lost(f"drive command failed: {_one_line(exc)}")
            return False
        self._last_sent = command
        self.counts["sent"] += 1
        self._callback(self.on_sent, command)
        return True

    def _lost(self, reason: str) -> None:
        """The connection failed: stop if it still answers, close it, schedule a reconnect."""
        self.counts["losses"] += 1
        self.last_error = reason
        adapter, self._adapter = self._adapter, None
        stop = self._stop_command("stop after a connection loss")
        if _quiet(adapter.drive, stop) is None:
            self.counts["stops_after_loss"] += 1
        _quiet(adapter.close)
        delay = self.backoff.next_delay()
        self._retry_at = time.monotonic() + delay
        self._set_state(LinkState.RECONNECTING, f"{reason}; reconnecting in {delay:g} s")

    def _reconnect(self) -> None:
        try:
            self._adapter = self._open()
        except Exception as exc:  # noqa: BLE001 - any failure is a failed attempt
            self.counts["reconnect_failures"] += 1
            self.last_error = _one_line(exc)
            delay = self.backoff.next_delay()
            self._retry_at = time.monotonic() + delay
            self._event("warn", f"reconnect failed: {self.last_error}; next in {delay:g} s")
            return
        self.counts["reconnects"] += 1
        self.backoff.reset()
        self._battery_at = time.monotonic()
        if self._send(self._stop_command("stop on reconnection")):   # connected once stopped
            self._set_state(LinkState.CONNECTED, f"reconnected to {self.toy_name}")

    def _shutdown(self, stop: RollCommand | None) -> None:
        adapter, self._adapter = self._adapter, None
        if adapter is None:
            return
        stop = stop or self._stop_command("stop on shutdown")
        error = _quiet(adapter.drive, stop)
        if error is None:
            self.counts["sent"] += 1
            self._callback(self.on_sent, stop)
        else:
            self._event("warn", f"stop on shutdown failed: {_one_line(error)}")
        error = _quiet(adapter.close)
        if error is not None:
            self._event("warn", f"disconnect failed: {_one_line(error)}")

    # -- helpers ------------------------------------------------------------------------------
    def _open(self) -> ToyAdapter:
        adapter = ToyAdapter(self.toy_factory())
        adapter.open()
        try:
            adapter.show_patches(self.patches)
        except BaseException:
            _quiet(adapter.close)
            raise
        self.toy_name = adapter.name
        return adapter

    def _stop_command(self, note: str) -> RollCommand:
        heading = self._last_sent.heading if self._last_sent is not None else 0
        return RollCommand(0, heading, False, (0.0, 0.0), note)

    def _set_state(self, state: LinkState, detail: str) -> None:
        self.state = state
        level = "info" if state in (LinkState.CONNECTED, LinkState.CLOSED) else "warn"
        self._event(level, f"sphero link {state.value}: {detail}")
        self._callback(self.on_state, state, detail)

    def _event(self, level: str, message: str) -> None:
        _quiet(self.on_event, level, message)

    def _callback(self, callback: Callable[..., None], *args) -> None:
        error = _quiet(callback, *args)
        if error is not None:
            self.counts["callback_errors"] += 1
            self._event("error", f"sphero link callback failed: {_one_line(error)}")


def _one_line(exc: BaseException) -> str:
    """``exc`` as one line: its message for SpheroConnectionError, else ``Type: message``."""
    text = str(exc) if isinstance(exc, SpheroConnectionError) else \
        f"{type(exc).__name__}: {exc}".rstrip(": ")
    return " ".join(text.split())
