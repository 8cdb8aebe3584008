"""A fake Sphero BOLT at the spherov2 API boundary (the methods hardware/sphero_link.py's
ToyAdapter calls), for hardware-free tests: it records every call and can be told to fail."""

from __future__ import annotations

import threading
from typing import Self

from spherov2.commands.drive import DriveFlags
from spherov2.commands.power import BatteryVoltageStates
from spherov2.toy.bolt import BOLT


class FakeLinkError(ConnectionError):
    """What a fake call raises when it is told to fail (a dropped Bluetooth link)."""


class _LedControl:
    def __init__(self, toy: FakeBolt) -> None:
        self.toy = toy

    def set_leds(self, mapping: dict) -> None:
        self.toy._call("set_leds", dict(mapping))


class FakeBolt:
    """Records calls in ``calls`` [(name, args)] and drive commands in ``drives``
    [(speed, heading, reverse)]; a method whose name is in ``fail`` raises FakeLinkError."""

    LEDs = BOLT.LEDs

    def __init__(self, name: str = "SB-FAKE", address: str = "00:11:22:33:44:55") -> None:
        self.name, self.address = name, address
        self.calls: list[tuple[str, tuple]] = []
        self.drives: list[tuple[int, int, bool]] = []
        self.fail: set[str] = set()
        self.connected = False
        self.battery_v = 4.05
        self.battery_state = BatteryVoltageStates.OK
        self.multi_led_control = _LedControl(self)
        self._lock = threading.Lock()

    def _call(self, name: str, *args) -> None:
        with self._lock:
            self.calls.append((name, args))
        if name in self.fail:
            raise FakeLinkError(f"fake {name} failed")
        if name not in ("__enter__", "__exit__") and not self.connected:
            raise RuntimeError("Use toys in context manager")   # what spherov2 raises

    def __enter__(self) -> Self:
        self._call("__enter__")
        self.connected = True
        return self

    def __exit__(self, *exc) -> None:
        self.connected = False
        self._call("__exit__")

    def wake(self) -> None:
        self._call("wake")

    def drive_with_heading(self, speed: int, heading: int, flags: DriveFlags) -> None:
        assert isinstance(speed, int) and isinstance(heading, int), (speed, heading)
        assert 0 <= speed <= 255 and 0 <= heading <= 359, (speed, heading)
        self._call("drive_with_heading", speed, heading, flags)
        self.drives.append((speed, heading, bool(flags & DriveFlags.BACKWARD)))

    def set_compressed_frame_player_one_color(self, r: int, g: int, b: int) -> None:
        self._call("set_compressed_frame_player_one_color", r, g, b)

    def draw_compressed_frame_player_fill(self, x1, y1, x2, y2, r, g, b) -> None:
        self._call("draw_compressed_frame_player_fill", x1, y1, x2, y2, r, g, b)

    def get_battery_voltage(self) -> float:
        self._call("get_battery_voltage")
        return self.battery_v

    def get_battery_voltage_state(self) -> BatteryVoltageStates:
        self._call("get_battery_voltage_state")
        return self.battery_state

    def names(self) -> list[str]:
        """The names of the calls so far, in order."""
        with self._lock:
            return [name for name, _ in self.calls]
