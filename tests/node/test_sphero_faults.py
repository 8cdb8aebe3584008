"""Bluetooth faults under the running sphero_driver node, through the fake toy (the spherov2 API
seam of tests/fake_sphero.py): the link drops while driving (drive fails: no stop possible; the
heartbeat fails: the stop still goes out), scans fail several times before the toy is found
again (reconnect with exponential back-off), a call blocks the link for a while, and the node
is shut down while disconnected. Throughout, no exception escapes the node (it keeps spinning
and reporting), commands given while disconnected are dropped and never replayed, and every new
connection starts with a stop."""

from __future__ import annotations

import threading
import time

import pytest
from adnode_ros.hardware.sphero_link import LinkState, SpheroConnectionError
from adnode_ros.nodes.sphero_driver import SpheroDriver
from diagnostic_msgs.msg import DiagnosticArray
from fake_sphero import FakeBolt, FakeLinkError
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.parameter import Parameter

BACKOFF_INITIAL_S, BACKOFF_MAX_S = 0.05, 0.2
#: Failed scans before the toy answers again: delays 0.05, 0.1, 0.2, 0.2, 0.2 s.
FAILED_SCANS = 5


class FlakyRadio:
    """The toy factory: hands out toys, or raises as a failed scan does (``failing`` more
    times); records when each scan was tried (monotonic s)."""

    def __init__(self, toys: list[FakeBolt]) -> None:
        self.toys = toys
        self.failing = 0
        self.scans: list[float] = []
        self.errors = [SpheroConnectionError("no Sphero BOLT found in a 0.1 s scan"),
                       OSError("[Errno 19] No such device"), FakeLinkError("le-connection-abort"),
                       TimeoutError("scan timed out")]

    def __call__(self) -> FakeBolt:
        self.scans.append(time.monotonic())
        if self.failing:
            self.failing -= 1
            raise self.errors[self.failing % len(self.errors)]
        if not self.toys:
            raise SpheroConnectionError("no Sphero BOLT found")
        return self.toys.pop(0)


def cmd(probe, u_forward: float, u_turn: float = 0.0) -> None:
    msg = Twist()
    msg.linear.x, msg.angular.z = u_forward, u_turn
    probe.send("/cmd_vel", msg)


def diags(probe) -> list[dict[str, str]]:
    return probe.status("sphero_driver")


@pytest.fixture()
def graph(ros):
    def make(radio: FlakyRadio):
        params = {"use_sim_time": True, "battery_period_s": 0.05,   # no /clock: no timeouts
                  "reconnect_initial_s": BACKOFF_INITIAL_S, "reconnect_max_s": BACKOFF_MAX_S}
        driver = ros.add(SpheroDriver(toy_factory=radio, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()]))
        probe = ros.probe("sphero_fault_probe",
                          listen={"/cmd_applied": TwistStamped, "/diagnostics": DiagnosticArray},
                          publish={"/cmd_vel": Twist})
        assert ros.spin_until(lambda: probe.linked("/cmd_vel", "/cmd_applied"))
        return driver, probe

    return make


def test_losses_reconnect_with_backoff_start_stopped_and_never_raise(graph, ros):
    first, second, third = FakeBolt("SB-ONE"), FakeBolt("SB-TWO"), FakeBolt("SB-THREE")
    radio = FlakyRadio([first, second, third])
    driver, probe = graph(radio)
    applied = probe.got["/cmd_applied"]
    link = driver.link
    cmd(probe, 0.5)
    assert ros.spin_until(lambda: len(first.drives) == 2) and first.drives[-1] == (128, 0, False)

    # 1. the link drops mid-drive: the drive call fails, so does the stop; scans fail a while
    radio.failing = FAILED_SCANS
    first.fail = {"drive_with_heading"}
    cmd(probe, 1.0)
    assert ros.spin_until(lambda: link.state == LinkState.RECONNECTING)
    lost_at = time.monotonic()
    for u in (0.9, 0.8, 0.7):   # commands while disconnected: dropped, never replayed
        cmd(probe, u)
        ros.spin_for(0.02)
    assert ros.spin_until(lambda: link.state == LinkState.CONNECTED, timeout=10.0)
    assert link.counts["losses"] == 1 and link.counts["stops_after_loss"] == 0
    assert link.counts["reconnect_failures"] == FAILED_SCANS
    assert driver.counts["dropped_disconnected"] + link.counts["dropped_disconnected"] >= 3
    assert second.drives == [(0, 0, False)]   # the new connection starts stopped
    # exponential back-off between the scans: 0.05, 0.1, 0.2 (capped), 0.2, 0.2, 0.2 s
    assert len(radio.scans) == 1 + FAILED_SCANS + 1   # start-up, failures, success
    assert radio.scans[1] - lost_at >= -0.01   # the first retry waits BACKOFF_INITIAL_S
    want = [min(BACKOFF_INITIAL_S * 2**i, BACKOFF_MAX_S) for i in range(1, FAILED_SCANS + 1)]
    gaps = [b - a for a, b in zip(radio.scans[1:], radio.scans[2:])]
    assert all(gap >= 0.9 * w for gap, w in zip(gaps, want, strict=True)), (gaps, want)
    cmd(probe, 0.25)
    assert ros.spin_until(lambda: len(second.drives) == 2)
    assert second.drives[-1] == (64, 0, False)   # not one of the dropped commands

    # 2. the heartbeat (battery read) fails but drive still answers: the stop goes out
    second.fail = {"get_battery_voltage"}
    assert ros.spin_until(lambda: link.counts["losses"] == 2)
    assert second.drives[-1] == (0, 0, False) and link.counts["stops_after_loss"] == 1
    assert ros.spin_until(lambda: link.state == LinkState.CONNECTED and third.drives)
    assert third.drives == [(0, 0, False)]

    # 3. a call that blocks (spherov2 waits up to 10 s for an answer): the node goes on
    gate = threading.Event()
    original = third.drive_with_heading

    def slow_drive(speed, heading, flags):
        gate.wait(5.0)
        original(speed, heading, flags)

    third.drive_with_heading = slow_drive
    commands = driver.counts["commands"]
    cmd(probe, 0.4)
    assert ros.spin_until(lambda: driver.counts["commands"] == commands + 1)
    ros.spin_for(0.1)   # the worker is now stuck in drive(0.4)
    for k, u in enumerate((0.3, 0.2, 0.1)):   # the node still takes commands ...
        cmd(probe, u)
        assert ros.spin_until(lambda n=k: driver.counts["commands"] == commands + 2 + n)
    gate.set()
    assert ros.spin_until(lambda: len(third.drives) == 3)
    # ... and the link sends the newest once it is free, not a late queue of old ones
    assert third.drives == [(0, 0, False), (102, 0, False), (26, 0, False)]
    assert link.counts["superseded"] == 2

    # what the robot accepted is all /cmd_applied reports: none of the dropped commands
    # (the start-up stop went out before the probe matched)
    assert ros.spin_until(lambda: len(applied) == 6)
    assert [round(abs(u.twist.linear.x) * 255) for u in applied] == [128, 0, 64, 0, 102, 26]
    # diagnostics went on through all of it and say what happened
    assert ros.spin_until(lambda: diags(probe) and diags(probe)[-1].get("link_losses") == "2",
                          timeout=3.0)
    assert diags(probe)[-1]["connection"] == "connected"


def test_shutdown_while_disconnected_neither_raises_nor_hangs(graph, ros):
    toy = FakeBolt()
    radio = FlakyRadio([toy])
    driver, probe = graph(radio)
    toy.fail = {"drive_with_heading", "get_battery_voltage", "__exit__"}
    cmd(probe, 0.5)
    assert ros.spin_until(lambda: driver.link.state == LinkState.RECONNECTING)
    ros.executor.remove_node(driver)
    driver.destroy_node()   # no toy to stop: reports and closes
    assert driver.link.state == LinkState.CLOSED   # set only once the worker has ended
