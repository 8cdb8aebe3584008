"""``adnode demo``: the closed-loop diff-drive demo through the ROS graph.

Starts the sim_bridge (lock-step, MuJoCo diff-drive) and the scripted_driver as separate
processes, lets them close the loop over /sim/ground_truth and /cmd_vel, and plots the run.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from adnode_ros.launching import NodeProcess
from adnode_ros.robots import get_robot

DEMO_START = (1.0, 0.8, 0.0, 0.0, 0.0, 0.0)
DEMO_TIMEOUT_S = 300.0


def run_demo(out_dir: Path, steps: int = 150, field: str = "radial", seed: int = 0) -> int:
    """Run the demo; writes ``out_dir/demo_trajectory.png``; returns 0 on a clean run."""
    from adnode_ros.sim.plotting import plot_trajectory

    out_dir.mkdir(parents=True, exist_ok=True)
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                           "LOCALHOST")}
    record = out_dir / "demo_run.npz"
    record.unlink(missing_ok=True)
    bridge = NodeProcess("sim_bridge", {"robot": "diffdrive", "field": field, "seed": seed,
                                        "initial_state": list(DEMO_START),
                                        "camera_enabled": False, "lockstep_wait_s": 0.5},
                         log_dir=out_dir, env=env)
    driver = NodeProcess("scripted_driver", {"max_steps": steps, "record_path": str(record)},
                         log_dir=out_dir, env=env)
    try:
        driver_rc = driver.wait(DEMO_TIMEOUT_S)
    finally:
        driver.stop()
        bridge_rc = bridge.stop()
    if driver_rc != 0 or not record.exists():
        print(f"demo failed: scripted_driver exited {driver_rc}; see {driver.log_path} and "
              f"{bridge.log_path}")
        return 1
    run = np.load(record)
    states = run["states"]
    png = out_dir / "demo_trajectory.png"
    spec = get_robot("diffdrive")
    dist = float(np.hypot(*states[-1, :2]))
    plot_trajectory(states, spec, png, title=f"sim_bridge + scripted_driver, {field} field\n"
                    f"{len(states) - 1} steps, final distance {dist * 1000:.1f} mm")
    print(f"demo: {len(states) - 1} lock-step control steps over ROS, final distance to goal "
          f"{dist * 1000:.1f} mm (bridge exit {bridge_rc}); plot: {png}")
    return 0 if bridge_rc == 0 else 1
