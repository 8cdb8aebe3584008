"""The Sphero BOLT's command mapping (docs/architecture.md "Sphero commands"), the driver's
watchdog and
stamp rule, and the Bluetooth link against a fake toy: connect, stop on loss, reconnect."""

from __future__ import annotations

import math
import time

import pytest
from adnode_ros.hardware.sphero_commands import U_TURN_MAX, SpheroCommandMapper
from adnode_ros.hardware.sphero_driver_core import OdomStamps, SpheroDriverSettings
from adnode_ros.hardware.sphero_link import (
    BackOff,
    LinkState,
    SpheroConnectionError,
    SpheroLink,
    find_bolt,
)
from adnode_ros.settings import SettingsError, from_mapping
from adnode_ros.stamps import StalenessWatchdog
from fake_sphero import FakeBolt
from spherov2.commands.drive import DriveFlags

#: (u_forward, u_turn rad) -> (speed, heading deg, reverse), worked out by hand from
#: speed = round(255·|u_f|), heading = (previous - degrees(u_turn)) mod 360, starting at 0:
#: the commands before any measured heading (relative to the last commanded one).
SEQUENCE = [
    ((0.5, 0.0), (128, 0, False)),                        # 127.5 rounds to even
    ((1.0, math.radians(30.0)), (255, 330, False)),       # 0 - 30 = -30 -> 330
    ((-0.2, -math.pi / 4), (51, 15, True)),              # 330 + 45 = 375 -> 15; reverse
    ((3.0, 2.0), (255, 330, False)),                      # clipped to (1, pi/4): 15 - 45
    ((0.0, -0.1), (0, 336, False)),                       # 330 + 5.7296 = 335.73 -> 336
    ((-1.0, 0.0), (255, 336, True)),
    ((math.nan, 0.3), (0, 336, False)),                   # non-finite: stop, heading held
    ((-0.001, 0.0), (0, 336, True)),                      # 0.255 rounds to 0, reverse kept
    ((0.004, 0.0), (1, 336, False)),                      # 1.02 -> 1
]


def test_the_mapping_gives_the_hand_computed_speed_heading_pairs():
    mapper = SpheroCommandMapper()
    got = [mapper.command(*u) for u, _ in SEQUENCE]
    assert [(c.speed, c.heading, c.reverse) for c in got] == [want for _, want in SEQUENCE]
    assert got[2].applied == (-51 / 255, -math.pi / 4)
    assert got[3].applied == (1.0, U_TURN_MAX)
    assert "u_forward 3 clipped to 1" in got[3].note and "u_turn 2 clipped" in got[3].note
    assert "non-finite" in got[6].note and got[6].applied == (0.0, 0.0)
    assert got[0].note == "" and got[0].applied == (128 / 255, 0.0)
    assert mapper.heading_deg == pytest.approx(330 + math.degrees(0.1))


#: (u_turn rad, measured heading deg) -> heading sent, by hand: (measured - degrees(u_turn))
#: mod 360, rounded.
RELATIVE = [((0.0, 100.0), 100), ((math.radians(30.0), 100.0), 70),
            ((-math.pi / 4, 350.0), 35), ((2.0, 10.0), 325),   # clipped to pi/4: 10 - 45
            ((math.radians(10.0), 0.4), 350)]


def test_u_turn_steers_relative_to_the_measured_heading():
    mapper = SpheroCommandMapper(initial_heading_deg=200.0)
    got = [mapper.command(0.5, turn, measured).heading for (turn, measured), _ in RELATIVE]
    assert got == [want for _, want in RELATIVE]


def test_the_commanded_heading_cannot_wind_up():
    """A robot that does not turn (its measured heading stays at 90°) under a steady full
    turn command: the commanded heading stays 45° from it, where an integrated one would
    have run round the circle."""
    mapper = SpheroCommandMapper(initial_heading_deg=90.0)
    for _ in range(20):
        command = mapper.command(1.0, U_TURN_MAX, measured_heading_deg=90.0)
        gap = (command.heading - 90.0 + 180.0) % 360.0 - 180.0
        assert abs(gap) <= 45.0
    assert command.heading == 45


def test_a_non_finite_measured_heading_stops_the_robot():
    mapper = SpheroCommandMapper(initial_heading_deg=90.0)
    command = mapper.command(0.8, 0.1, math.nan)
    assert command.is_stop and command.heading == 90 and "measured heading" in command.note


def test_odom_stamps_keep_the_newest_heading():
    def quat(yaw):
        return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))

    stamps = OdomStamps()
    assert stamps.latest_yaw is None and stamps.heading_deg(0.0) is None
    stamps.odometry(10, quat(0.5))
    stamps.odometry(5, quat(1.5))             # older: ignored
    stamps.odometry(20, (0.0, 0.0, 0.0, 0.0))   # no valid orientation: the last heading kept
    stamps.odometry(30, (math.nan, 0.0, 0.0, 1.0))
    assert stamps.latest_ns == 30 and stamps.latest_yaw == pytest.approx(0.5)
    # heading in the BOLT's frame: clockwise degrees from the yaw it faces at heading 0
    assert stamps.heading_deg(0.0) == pytest.approx(360 - math.degrees(0.5))
    assert stamps.heading_deg(0.5) == pytest.approx(0.0)


def test_positive_turn_is_counter_clockwise_and_the_heading_stays_a_float():
    mapper = SpheroCommandMapper(initial_heading_deg=90.0)
    for _ in range(3):   # three turns of 0.4 deg: a rounded heading would never move
        mapper.command(0.0, math.radians(0.4))
    assert mapper.heading_deg == pytest.approx(88.8)
    assert mapper.command(0.0, 0.0).heading == 89


def test_halves_round_to_even_and_the_heading_wraps_at_360():
    assert SpheroCommandMapper(22.5).command(0.0, 0.0).heading == 22
    assert SpheroCommandMapper(23.5).command(0.0, 0.0).heading == 24
    assert SpheroCommandMapper(359.5).command(0.0, 0.0).heading == 0
    assert SpheroCommandMapper(359.4).command(0.0, 0.0).heading == 359
    assert SpheroCommandMapper(-90.0).heading_deg == 270.0
    stop = SpheroCommandMapper(400.0).stop("why")
    assert (stop.speed, stop.heading, stop.reverse, stop.note) == (0, 40, False, "why")


def test_backoff_doubles_up_to_its_maximum_and_resets():
    backoff = BackOff(0.5, 4.0)
    assert [backoff.next_delay() for _ in range(6)] == [0.5, 1.0, 2.0, 4.0, 4.0, 4.0]
    backoff.reset()
    assert backoff.next_delay() == 0.5
    with pytest.raises(ValueError):
        BackOff(1.0, 0.5)


def test_the_watchdog_fires_once_per_silence():
    dog = StalenessWatchdog(0.5)
    assert not dog.expired(10**9)                 # no command yet: nothing to stop
    dog.heard(10**9)
    assert not dog.expired(1_500_000_000)         # exactly the timeout: still fresh
    assert dog.expired(1_500_000_001)
    assert not dog.expired(3 * 10**9)             # once
    dog.heard(5 * 10**9)
    assert not dog.expired(2 * 10**9)             # the clock went back: wait again from 2 s
    assert dog.expired(2_600_000_000)
    assert dog.expirations == 2


def test_applied_commands_take_the_latest_odometry_stamp():
    stamps = OdomStamps()
    assert stamps.stamp(fallback_ns=7) == 7 and stamps.unpaired == 1
    stamps.odometry(200)
    stamps.odometry(100)    # older: ignored
    assert stamps.stamp(fallback_ns=7) == 200 and stamps.unpaired == 1


@pytest.mark.parametrize("params, message", [
    ({"front_patch_rect": [0, 0, 8, 1]}, "LED patch rectangle"),
    ({"rear_patch_rect": [3, 0, 2, 1]}, "LED patch rectangle"),
    ({"front_patch_rgb": [0, 0, 256]}, "colour"),
    ({"rear_patch_rgb": [0, 0]}, "rear_patch_rgb"),
    ({"reconnect_initial_s": 2.0, "reconnect_max_s": 1.0}, "back-off"),
    ({"command_timeout_s": 0.0}, "command_timeout_s"),
    ({"connect_attempts": 0}, "connect_attempts"),
])
def test_bad_settings_name_what_is_wrong(params, message):
    with pytest.raises(SettingsError, match=message):
        from_mapping(SpheroDriverSettings, params, source="sphero_driver.yaml")


def fast_link(factory, **kwargs) -> SpheroLink:
    settings = SpheroDriverSettings(reconnect_initial_s=0.01, reconnect_max_s=0.04)
    return SpheroLink(factory, settings.patches(), settings.backoff(),
                      kwargs.pop("battery_period_s", 60.0), **kwargs)


def wait_for(predicate, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return False


def test_connect_shows_the_patches_and_stops_then_close_stops_and_disconnects():
    toy = FakeBolt()
    sent = []
    link = fast_link(lambda: toy, on_sent=sent.append)
    mapper = SpheroCommandMapper(90.0)
    link.connect(1, mapper.stop("start"))
    assert toy.calls[:6] == [
        ("__enter__", ()), ("wake", ()), ("set_leds", ({led: 0 for led in FakeBolt.LEDs},)),
        ("set_compressed_frame_player_one_color", (0, 0, 0)),
        ("draw_compressed_frame_player_fill", (2, 0, 5, 1, 255, 0, 0)),
        ("draw_compressed_frame_player_fill", (2, 6, 5, 7, 0, 0, 255))]
    assert toy.calls[6] == ("drive_with_heading", (0, 90, DriveFlags.FORWARD))
    assert link.state == LinkState.CONNECTED and "SB-FAKE" in link.toy_name
    link.send(mapper.command(-0.5, 0.0))
    assert wait_for(lambda: len(toy.drives) == 2)
    assert toy.calls[-1] == ("drive_with_heading", (128, 90, DriveFlags.BACKWARD))
    link.close(mapper.stop("shutdown"))
    assert toy.drives[-1] == (0, 90, False) and toy.names()[-1] == "__exit__"
    assert link.state == LinkState.CLOSED
    assert [c.speed for c in sent] == [0, 128, 0]


def test_a_failed_start_is_one_clear_error_after_every_attempt():
    def no_toy():
        raise SpheroConnectionError("no Sphero BOLT found in a 1 s Bluetooth scan")

    link = fast_link(no_toy)
    with pytest.raises(SpheroConnectionError, match=r"^no Sphero BOLT found in a 1 s "
                       r"Bluetooth scan \(after 2 attempts\)$"):
        link.connect(2, SpheroCommandMapper().stop())
    assert link.counts["connect_failures"] == 2 and link.state == LinkState.CLOSED

    def no_bluetooth():
        raise SpheroConnectionError("no Sphero BOLT found: no D-Bus", permanent=True)

    link = fast_link(no_bluetooth)
    with pytest.raises(SpheroConnectionError, match=r"^no Sphero BOLT found: no D-Bus$"):
        link.connect(5, SpheroCommandMapper().stop())
    assert link.counts["connect_failures"] == 1     # retrying cannot help


def test_a_lost_link_stops_when_it_can_and_reconnects_with_a_stop_first():
    first, second = FakeBolt("SB-ONE"), FakeBolt("SB-TWO")
    toys = [first, second]
    states = []
    link = fast_link(lambda: toys.pop(0), battery_period_s=0.02,
                     on_state=lambda state, detail: states.append(state))
    mapper = SpheroCommandMapper()
    link.connect(1, mapper.stop())
    link.send(mapper.command(1.0, math.radians(40.0)))    # heading 320
    assert wait_for(lambda: len(first.drives) == 2)
    first.fail = {"get_battery_voltage"}                 # the heartbeat notices the loss
    assert wait_for(lambda: len(second.drives) == 1)
    assert first.drives[-1] == (0, 320, False)            # the stop still got through
    assert first.names()[-1] == "__exit__" and link.counts["stops_after_loss"] == 1
    assert second.drives == [(0, 320, False)]            # a new connection starts stopped
    assert states == [LinkState.CONNECTED, LinkState.RECONNECTING, LinkState.CONNECTED]
    second.fail = {"drive_with_heading"}
    link.send(mapper.command(0.5, 0.0))
    assert wait_for(lambda: link.state == LinkState.RECONNECTING)
    assert link.counts["losses"] == 2 and link.counts["stops_after_loss"] == 1
    link.send(mapper.command(0.5, 0.0))                  # no toy left to find: dropped
    assert wait_for(lambda: link.counts["reconnect_failures"] >= 2)
    link.close(mapper.stop())                             # never raises
    assert link.state == LinkState.CLOSED


def test_find_bolt_without_that_toy_says_so_in_one_line():
    with pytest.raises(SpheroConnectionError) as info:
        find_bolt("SB-NO-SUCH-TOY", 0.2)
    message = str(info.value)
    assert message.startswith("no Sphero BOLT named 'SB-NO-SUCH-TOY' found")
    assert "\n" not in message
