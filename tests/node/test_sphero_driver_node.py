"""In-process rclpy tests of sphero_driver with real messages and a fake BOLT at the spherov2
API boundary: the exact (speed, heading) pairs of a hand-written command sequence, /cmd_applied
stamped with the latest odometry, the stop on a stale command (node clock = the /clock the test
publishes), the stop on shutdown, battery and diagnostics; and the executable's one-line error
when no toy is found."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
from adnode_ros.hardware.sphero_link import SpheroConnectionError
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.sphero_driver import EXIT_NO_TOY, SpheroDriver
from adnode_ros.settings import SettingsError
from diagnostic_msgs.msg import DiagnosticArray
from fake_sphero import FakeBolt
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState

NS = 1_000_000_000
TIMEOUT_S = 0.3
#: (u_forward, u_turn rad), the odometry's yaw (rad) -> the (speed, heading deg, reverse) the
#: toy must get, by hand from docs/architecture.md: speed = round(255·|u_f|), heading =
#: (measured heading - degrees(u_turn)) mod 360, the measured heading = degrees(-yaw) mod 360
#: (yaw_at_zero_rad 0).
COMMANDS = [
    ((0.5, 0.0), 0.0, (128, 0, False)),
    ((1.0, math.radians(30.0)), 0.0, (255, 330, False)),
    ((-0.2, -math.pi / 4), math.radians(-90.0), (51, 135, True)),   # 90 + 45
    ((3.0, 2.0), math.radians(10.0), (255, 305, False)),            # clipped: 350 - 45
    ((0.0, -0.1), math.radians(-20.0), (0, 26, False)),             # 20 + 5.73
    ((-1.0, 0.0), math.pi, (255, 180, True)),
]
APPLIED, BATTERY = "/cmd_applied", "/sphero/battery"


def sphero_probe(ros):
    """The test node: publishes /cmd_vel, /robot/odom and /clock; records what the driver
    publishes."""
    return ros.probe("sphero_probe",
                     listen={APPLIED: TwistStamped, BATTERY: BatteryState,
                             "/diagnostics": DiagnosticArray},
                     publish={"/cmd_vel": Twist, "/robot/odom": Odometry, "/clock": Clock})


def diags(probe) -> list[dict[str, str]]:
    return probe.status("sphero_driver")


def cmd(probe, u_forward: float, u_turn: float) -> None:
    msg = Twist()
    msg.linear.x, msg.angular.z = u_forward, u_turn
    probe.send("/cmd_vel", msg)


def odom(probe, stamp: int, yaw: float = 0.0) -> None:
    msg = Odometry()
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), \
        math.cos(yaw / 2)
    msg.header.stamp = conv.stamp_msg(stamp)
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    probe.send("/robot/odom", msg)


def clock(probe, stamp: int) -> None:
    probe.send("/clock", Clock(clock=conv.stamp_msg(stamp)))


@pytest.fixture()
def driver_graph(ros):
    def make(toy: FakeBolt, **params):
        overrides = [Parameter(k, value=v) for k, v in
                     {"use_sim_time": True, "command_timeout_s": TIMEOUT_S,
                      "battery_period_s": 0.2, **params}.items()]
        driver = ros.add(SpheroDriver(toy_factory=lambda: toy, parameter_overrides=overrides))
        probe = sphero_probe(ros)
        assert ros.spin_until(lambda: probe.linked("/cmd_vel", "/robot/odom", "/clock",
                                                   APPLIED))
        return driver, probe

    return make


def test_exact_roll_commands_applied_stamps_and_the_stop_on_a_stale_command(driver_graph, ros):
    toy = FakeBolt()
    driver, probe = driver_graph(toy)
    applied_msgs, battery = probe.got[APPLIED], probe.got[BATTERY]
    assert toy.drives == [(0, 0, False)]            # connected at rest, patches shown
    t = 10 * NS
    clock(probe, t)
    assert ros.spin_until(lambda: driver.get_clock().now().nanoseconds == t)
    for k, ((u_forward, u_turn), yaw, want) in enumerate(COMMANDS):
        odom_stamp = t - NS // 60
        odom(probe, odom_stamp, yaw)
        assert ros.spin_until(lambda s=odom_stamp: driver.stamps.latest_ns == s)
        cmd(probe, u_forward, u_turn)
        assert ros.spin_until(lambda n=k: len(toy.drives) == n + 2 and
                              len(applied_msgs) == n + 1), f"command {k} never reached the toy"
        assert toy.drives[-1] == want, f"command {k}"
        applied = applied_msgs[-1]
        assert conv.stamp_ns(applied.header.stamp) == odom_stamp
        speed, _, reverse = want
        assert applied.twist.linear.x == pytest.approx((-speed if reverse else speed) / 255)
        assert applied.twist.angular.z == pytest.approx(max(-math.pi / 4,
                                                            min(math.pi / 4, u_turn)))
        t += 4 * NS // 60                             # one control step: still fresh
        clock(probe, t)
        assert ros.spin_until(lambda s=t: driver.get_clock().now().nanoseconds == s)
    assert ros.spin_until(lambda: driver.get_clock().now().nanoseconds == t)
    assert len(toy.drives) == len(COMMANDS) + 1      # no stop while commands are fresh
    t -= 4 * NS // 60                                 # the clock when the last command came
    clock(probe, t + round(0.9 * TIMEOUT_S * NS))
    ros.spin_for(0.3)
    assert len(toy.drives) == len(COMMANDS) + 1      # 0.9 timeout after the last: no stop
    clock(probe, t + round(1.5 * TIMEOUT_S * NS))
    assert ros.spin_until(lambda: len(toy.drives) == len(COMMANDS) + 2), "no stop on timeout"
    assert toy.drives[-1] == (0, 180, False)          # speed 0, heading held
    assert ros.spin_until(lambda: len(applied_msgs) == len(COMMANDS) + 1)
    assert (applied_msgs[-1].twist.linear.x, applied_msgs[-1].twist.angular.z) == (0.0, 0.0)
    clock(probe, t + 3 * TIMEOUT_S * NS)
    ros.spin_for(0.3)
    assert len(toy.drives) == len(COMMANDS) + 2      # one stop per silence
    cmd(probe, 0.25, 0.0)                              # a new command drives again
    assert ros.spin_until(lambda: len(toy.drives) == len(COMMANDS) + 3)
    assert toy.drives[-1] == (64, 180, False)        # relative to the last odometry's yaw
    assert ros.spin_until(lambda: battery and diags(probe))
    assert battery[-1].voltage == pytest.approx(4.05) and battery[-1].present
    assert math.isnan(battery[-1].percentage)
    assert ros.spin_until(lambda: diags(probe)[-1].get("timeout_stops") == "1")
    assert diags(probe)[-1]["connection"] == "connected"
    assert diags(probe)[-1]["battery_state"] == "OK"


def test_shutdown_stops_the_robot_and_disconnects(driver_graph, ros):
    toy = FakeBolt()
    driver, probe = driver_graph(toy, initial_heading_deg=45.0)
    cmd(probe, 0.8, 0.0)   # before any odometry: relative to the initial heading
    assert ros.spin_until(lambda: len(toy.drives) == 2)
    assert toy.drives[-1] == (204, 45, False)
    ros.executor.remove_node(driver)
    driver.destroy_node()
    assert toy.drives[-1] == (0, 45, False)
    assert toy.names()[-2:] == ["drive_with_heading", "__exit__"]
    assert not toy.connected


def test_no_toy_and_bad_parameters_raise_clear_errors(ros):
    def no_toy():
        raise SpheroConnectionError("no Sphero BOLT found in a 1 s Bluetooth scan")

    # two attempts: a warning, then the error (each log severity from its own call site)
    with pytest.raises(SpheroConnectionError, match=r"no Sphero BOLT found .*\(after 2"):
        SpheroDriver(toy_factory=no_toy, parameter_overrides=[
            Parameter("connect_attempts", value=2),
            Parameter("reconnect_initial_s", value=0.01)])
    with pytest.raises(SettingsError, match="unknown parameter"):
        SpheroDriver(toy_factory=FakeBolt,
                     parameter_overrides=[Parameter("no_such_parameter", value=1)])
    with pytest.raises(SettingsError, match="LED patch rectangle"):
        SpheroDriver(toy_factory=FakeBolt, parameter_overrides=[
            Parameter("front_patch_rect", value=[0, 0, 9, 1])])


def test_the_executable_without_a_toy_exits_with_one_error_line():
    out = subprocess.run(
        [sys.executable, "-m", "adnode_ros.nodes.sphero_driver", "--ros-args",
         "-p", "toy_name:=SB-NO-SUCH-TOY", "-p", "scan_timeout_s:=0.2",
         "-p", "connect_attempts:=2", "-p", "reconnect_initial_s:=0.05"],
        check=False, capture_output=True, text=True, timeout=60)
    assert out.returncode == EXIT_NO_TOY, out.stderr
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "no Sphero BOLT named 'SB-NO-SUCH-TOY' found" in errors[0]
    assert "Traceback" not in out.stderr
