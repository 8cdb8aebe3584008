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
import rclpy
from adnode_ros.hardware.sphero_link import SpheroConnectionError
from adnode_ros.nodes import conversions as conv
from adnode_ros.nodes.common import LOCKSTEP_QOS
from adnode_ros.nodes.sphero_driver import EXIT_NO_TOY, SpheroDriver
from adnode_ros.settings import SettingsError
from diagnostic_msgs.msg import DiagnosticArray
from fake_sphero import FakeBolt
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_spin import spin_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState

NS = 1_000_000_000
TIMEOUT_S = 0.3
#: (u_forward, u_turn rad) -> the (speed, heading deg, reverse) the toy must get, by hand from
#: DESIGN.md: speed = round(255·|u_f|), heading = (previous - degrees(u_turn)) mod 360 from 0.
COMMANDS = [
    ((0.5, 0.0), (128, 0, False)),
    ((1.0, math.radians(30.0)), (255, 330, False)),
    ((-0.2, -math.pi / 4), (51, 15, True)),
    ((3.0, 2.0), (255, 330, False)),          # clipped to (1, pi/4)
    ((0.0, -0.1), (0, 336, False)),           # 330 + 5.73 deg
    ((-1.0, 0.0), (255, 336, True)),
]


class Probe:
    """Publishes /cmd_vel, /robot/odom and /clock; records what the driver publishes."""

    def __init__(self, node) -> None:
        self.node = node
        self.applied: list[TwistStamped] = []
        self.battery: list[BatteryState] = []
        self.diags: list[dict[str, str]] = []
        node.create_subscription(TwistStamped, "/cmd_applied", self.applied.append,
                                 LOCKSTEP_QOS)
        node.create_subscription(BatteryState, "/sphero/battery", self.battery.append,
                                 LOCKSTEP_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, LOCKSTEP_QOS)
        self.pub_cmd = node.create_publisher(Twist, "/cmd_vel", LOCKSTEP_QOS)
        self.pub_odom = node.create_publisher(Odometry, "/robot/odom", LOCKSTEP_QOS)
        self.pub_clock = node.create_publisher(Clock, "/clock", LOCKSTEP_QOS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "sphero_driver":
                self.diags.append({kv.key: kv.value for kv in status.values})

    def cmd(self, u_forward: float, u_turn: float) -> None:
        msg = Twist()
        msg.linear.x, msg.angular.z = u_forward, u_turn
        self.pub_cmd.publish(msg)

    def odom(self, stamp: int) -> None:
        msg = Odometry()
        msg.header.stamp = conv.stamp_msg(stamp)
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        self.pub_odom.publish(msg)

    def clock(self, stamp: int) -> None:
        self.pub_clock.publish(Clock(clock=conv.stamp_msg(stamp)))


@pytest.fixture()
def driver_graph():
    made = []

    def make(toy: FakeBolt, **params):
        rclpy.init()
        overrides = [Parameter(k, value=v) for k, v in
                     {"use_sim_time": True, "command_timeout_s": TIMEOUT_S,
                      "battery_period_s": 0.2, **params}.items()]
        driver = SpheroDriver(toy_factory=lambda: toy, parameter_overrides=overrides)
        probe = Probe(rclpy.create_node("sphero_probe"))
        ex = SingleThreadedExecutor()
        ex.add_node(driver)
        ex.add_node(probe.node)
        made.append((ex, driver, probe))
        assert spin_until(ex, lambda: probe.pub_cmd.get_subscription_count() > 0
                          and probe.pub_odom.get_subscription_count() > 0
                          and probe.pub_clock.get_subscription_count() > 0
                          and probe.node.count_publishers("/cmd_applied") > 0)
        return driver, probe, ex

    yield make
    for ex, driver, probe in made:
        ex.shutdown()
        driver.destroy_node()   # a second call (after a test's own) does nothing
        probe.node.destroy_node()
    rclpy.try_shutdown()


def test_exact_roll_commands_applied_stamps_and_the_stop_on_a_stale_command(driver_graph):
    toy = FakeBolt()
    driver, probe, ex = driver_graph(toy)
    assert toy.drives == [(0, 0, False)]            # connected at rest, patches shown
    t = 10 * NS
    probe.clock(t)
    assert spin_until(ex, lambda: driver.get_clock().now().nanoseconds == t)
    for k, ((u_forward, u_turn), want) in enumerate(COMMANDS):
        odom_stamp = t - NS // 60
        probe.odom(odom_stamp)
        assert spin_until(ex, lambda s=odom_stamp: driver.stamps.latest_ns == s)
        probe.cmd(u_forward, u_turn)
        assert spin_until(ex, lambda n=k: len(toy.drives) == n + 2 and
                          len(probe.applied) == n + 1), f"command {k} never reached the toy"
        assert toy.drives[-1] == want, f"command {k}"
        applied = probe.applied[-1]
        assert conv.stamp_ns(applied.header.stamp) == odom_stamp
        speed, _, reverse = want
        assert applied.twist.linear.x == pytest.approx((-speed if reverse else speed) / 255)
        assert applied.twist.angular.z == pytest.approx(max(-math.pi / 4,
                                                            min(math.pi / 4, u_turn)))
        t += 4 * NS // 60                             # one control step: still fresh
        probe.clock(t)
        assert spin_until(ex, lambda s=t: driver.get_clock().now().nanoseconds == s)
    assert spin_until(ex, lambda: driver.get_clock().now().nanoseconds == t)
    assert len(toy.drives) == len(COMMANDS) + 1      # no stop while commands are fresh
    t -= 4 * NS // 60                                 # the clock when the last command came
    probe.clock(t + round(0.9 * TIMEOUT_S * NS))
    spin_until(ex, lambda: False, timeout=0.3)
    assert len(toy.drives) == len(COMMANDS) + 1      # 0.9 timeout after the last: no stop
    probe.clock(t + round(1.5 * TIMEOUT_S * NS))
    assert spin_until(ex, lambda: len(toy.drives) == len(COMMANDS) + 2), "no stop on timeout"
    assert toy.drives[-1] == (0, 336, False)          # speed 0, heading held
    assert spin_until(ex, lambda: len(probe.applied) == len(COMMANDS) + 1)
    assert (probe.applied[-1].twist.linear.x, probe.applied[-1].twist.angular.z) == (0.0, 0.0)
    probe.clock(t + 3 * TIMEOUT_S * NS)
    spin_until(ex, lambda: False, timeout=0.3)
    assert len(toy.drives) == len(COMMANDS) + 2      # one stop per silence
    probe.cmd(0.25, 0.0)                               # a new command drives again
    assert spin_until(ex, lambda: len(toy.drives) == len(COMMANDS) + 3)
    assert toy.drives[-1] == (64, 336, False)
    assert spin_until(ex, lambda: probe.battery and probe.diags)
    assert probe.battery[-1].voltage == pytest.approx(4.05) and probe.battery[-1].present
    assert math.isnan(probe.battery[-1].percentage)
    assert spin_until(ex, lambda: probe.diags[-1].get("timeout_stops") == "1")
    assert probe.diags[-1]["connection"] == "connected"
    assert probe.diags[-1]["battery_state"] == "OK"


def test_shutdown_stops_the_robot_and_disconnects(driver_graph):
    toy = FakeBolt()
    driver, probe, ex = driver_graph(toy, initial_heading_deg=45.0)
    probe.cmd(0.8, 0.0)
    assert spin_until(ex, lambda: len(toy.drives) == 2)
    assert toy.drives[-1] == (204, 45, False)
    ex.remove_node(driver)
    driver.destroy_node()
    assert toy.drives[-1] == (0, 45, False)
    assert toy.names()[-2:] == ["drive_with_heading", "__exit__"]
    assert not toy.connected


def test_no_toy_and_bad_parameters_raise_clear_errors():
    rclpy.init()
    try:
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
    finally:
        rclpy.try_shutdown()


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
