"""The force per axis the 3-D wind cells apply (issue 27), to size the 3-D model set's training
range: for every fan and crosswind cell of ``wind3d_*.yaml`` (the gust cell is beyond the
range by design) and seeds 0–15, the wind force along the task's reference positions (hover:
the start vertex, then the goal after the first second; circle: the time-indexed circle) at
every control step; prints each axis's 1st / 99th percentile and the largest |d| (N).

    python scripts/wind3d_ranges.py
"""

from __future__ import annotations

import numpy as np
from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.robots.quadrotor import DT

CELLS = ("wind3d_hover_fan_xyz", "wind3d_circle_fan_xyz", "wind3d_hover_crosswind_y",
         "wind3d_circle_crosswind_y")


def forces(name: str) -> np.ndarray:
    sc = load_scenario(scenario_dir() / f"{name}.yaml")
    ref = sc.position_reference()
    out = []
    for seed in sc.seeds:
        wind = sc.wind_field()
        wind.reset(seed)
        start = sc.start_state(seed)[:3]
        for k in range(sc.step_limit):
            t = k * DT
            p = (start if t < 1.0 else np.asarray(sc.goal)) if sc.task == "hover" \
                else np.asarray(ref.position(np.array([t]))[0])
            out.append(wind.force(np.asarray(p, dtype=float), t, k))
            wind.advance(DT)
    return np.array(out)


def main() -> None:
    every = []
    for name in CELLS:
        d = forces(name)
        every.append(d)
        q = np.percentile(d, [1, 99], axis=0)
        print(f"{name}: 1st pct {np.round(q[0], 2).tolist()}, 99th {np.round(q[1], 2).tolist()}"
              f", max |d| {np.round(np.abs(d).max(axis=0), 2).tolist()}")
    d = np.concatenate(every)
    q = np.percentile(d, [1, 99], axis=0)
    print(f"all cells: 1st pct {np.round(q[0], 2).tolist()}, 99th {np.round(q[1], 2).tolist()}")


if __name__ == "__main__":
    main()
