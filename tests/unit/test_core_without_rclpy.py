"""The core (everything but adnode_ros.nodes and adnode_ros.node_support) imports with rclpy
absent."""

import subprocess
import sys

BLOCK_ROS_AND_IMPORT_CORE = r"""
import importlib, pkgutil, sys

class BlockRos:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("rclpy", "rosidl_runtime_py", "rcl_interfaces"):
            raise ImportError(f"{name} is blocked: the core must not import ROS")
        return None

sys.meta_path.insert(0, BlockRos())
import adnode_ros
names = [m.name for m in pkgutil.walk_packages(adnode_ros.__path__, "adnode_ros.")
         if not m.name.startswith(("adnode_ros.nodes", "adnode_ros.node_support"))]
for name in names:
    importlib.import_module(name)
assert "rclpy" not in sys.modules
print(len(names))
"""


def test_core_imports_with_rclpy_blocked():
    out = subprocess.run([sys.executable, "-c", BLOCK_ROS_AND_IMPORT_CORE], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.strip()) >= 10  # the core's modules were all found and imported


def test_a_node_module_does_need_rclpy():
    """Guard against the blocker being a no-op: importing a node fails with rclpy blocked."""
    code = BLOCK_ROS_AND_IMPORT_CORE.split("import adnode_ros")[0] + \
        "import adnode_ros.nodes.sim_bridge\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode != 0 and "blocked" in out.stderr
