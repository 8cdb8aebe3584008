"""Sphero data from the sim stand-in, written as the live graph would record it (no ROS).

The paper's protocol (Section 6, "Data Collection"): random actions from random start points,
about 2,000 (state, action, next state) pairs per texture, no crossings between textures, the
assigned friction coefficient as the privileged label. ``collect_sphero`` runs, per layout
(default ``bare_table`` then ``all_paper``: one texture each), ``episodes`` episodes of
``steps`` control steps on the stand-in (``sim/sphero.py``, random start poses), closing the
loop exactly as the graph does:

    stand-in frames (60 fps) -> blob tracker -> state estimator (a state every 4 frames)
      -> random_driver's core -> the Sphero command mapping -> the stand-in

with the graph's classes (``perception.pipeline.CameraPipeline``, ``collect.random_driver``,
``perception.texture_labeler``). Topics, stamped with sim time on the 60 fps frame grid:
``/robot/odom`` (the estimated state, as ``state_estimator`` publishes it), ``/sim/env_factors``
(``texture_labeler``'s label of the tracked position), ``/cmd_vel`` and ``/cmd_applied`` (the
action, stamped with the state it answered), and ``/sim/ground_truth`` (the stand-in's true
state, for checking the camera pipeline; hardware bags have none). Train on it with
``adnode train sphero --data <bag> --state-topic /robot/odom``. Episodes follow each other
``EPISODE_GAP_S`` apart. A frame whose patches are lost gives no state (the reader cuts the
trajectory there) and the last action is held, as the bridge would wait for a command.

The random actions (ours; the paper says only "random actions") are the nominal action plus
N(0, σ) with σ = (0.5, 0.15) (:data:`COLLECT_NOISE_SIGMA`), clipped and held 5 steps: u_turn
steers relative to the measured heading (hardware/sphero_commands.py), so a held u_turn is a
steady turn, and σ 0.15 covers the ±0.3 rad per step the Sphero MPPI presets sample within
(the stand-in turns at most about 0.4 rad per 4/60 s step).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from adnode_ros.collect.random_driver import RandomDriver, RandomDriverSettings
from adnode_ros.collect.step_writer import StepWriter
from adnode_ros.data.bag_io import BagWriter
from adnode_ros.perception.state_estimator import StateEstimatorSettings
from adnode_ros.perception.texture_labeler import TextureLabeler
from adnode_ros.robots import get_robot
from adnode_ros.robots.sphero import (
    CAMERA_FPS,
    DT,
    FRAMES_PER_STEP,
    state_from_pose_velocity,
)
from adnode_ros.settings import setting
from adnode_ros.stamps import EPISODE_GAP_S, NS_PER_S

#: Seed streams, so a test set differs from the training set at equal seeds.
TRAIN_STREAM, TEST_STREAM = 0, 1
#: The random actions' noise [u_forward, u_turn rad] around the nominal zero (module docstring).
COLLECT_NOISE_SIGMA = (0.5, 0.15)


@dataclass(frozen=True)
class SpheroCollectSettings:
    """What ``adnode collect sphero`` runs."""

    layouts: tuple[str, ...] = setting(("bare_table", "all_paper"), "texture layouts, one "
                                       "block of episodes each (one texture per layout: the "
                                       "paper collects no crossings)")
    episodes: int = setting(20, "episodes per layout")
    steps: int = setting(100, "control steps per episode (100 = 6.7 s; 20 × 100 = the paper's "
                         "~2000 pairs per texture)")
    seed: int = setting(0, "seed of the start poses and the action draws")
    test_set: bool = setting(False, "draw from the test stream of the seed")
    mode: str = setting("nominal_noise", "random_driver mode: uniform | nominal_noise")
    noise_sigma: tuple[float, ...] = setting(COLLECT_NOISE_SIGMA, "nominal_noise: standard "
                                             "deviation [u_forward, u_turn rad]")
    hold_steps: int = setting(5, "steps each random action is held")
    camera_width: int = setting(640, "camera image width, px")
    camera_height: int = setting(480, "camera image height, px")

    def __post_init__(self) -> None:
        if not self.layouts or self.episodes < 1 or self.steps < 2:
            raise ValueError("need at least one layout, one episode and two steps per episode")


@dataclass(frozen=True)
class CollectReport:
    """Where the bag went and what it holds: pairs (state, action, next state) per layout,
    lost frames, steps the boundary rule drove, and the camera pipeline's position error
    against the ground truth (RMS, m)."""

    path: Path
    pairs: dict[str, int]
    lost_frames: int
    return_steps: int
    odom_position_rmse_m: float


def _stamp(frame: int) -> int:
    return round(frame * NS_PER_S / CAMERA_FPS)


def collect_sphero(out_path: str | Path, settings: SpheroCollectSettings | None = None,
                   progress: bool = True, split_duration_s: float | None = None
                   ) -> CollectReport:
    """Record the stand-in's random-action episodes into a new bag (module docstring)."""
    from adnode_ros.perception.pipeline import CameraPipeline
    from adnode_ros.sim.sphero import SpheroSim

    s = settings or SpheroCollectSettings()
    spec = get_robot("sphero")
    odom_spec = get_robot("diffdrive")   # state_estimator publishes its [x, y, θ, ẋ, ẏ, ω]
    stream = TEST_STREAM if s.test_set else TRAIN_STREAM
    estimator = StateEstimatorSettings(fps=CAMERA_FPS, control_dt_s=DT, mode="stamp")
    gap_frames = round(EPISODE_GAP_S * CAMERA_FPS)
    pairs: dict[str, int] = {}
    lost = returning = 0
    sq_err: list[float] = []
    frame = 0
    with BagWriter(Path(out_path), robot=spec.name, split_duration_s=split_duration_s) as bag:
        writer = StepWriter(bag, spec, ["odom", "env", "command", "applied", "truth"])
        for li, layout in enumerate(s.layouts):
            sim = SpheroSim(layout, camera=True, width=s.camera_width, height=s.camera_height,
                            random_start=True)
            labeler = TextureLabeler(layout=sim.layout)
            driver = RandomDriver(RandomDriverSettings(
                mode=s.mode, noise_sigma=s.noise_sigma, hold_steps=s.hold_steps,
                layout=layout,
                seed=int(np.random.SeedSequence([s.seed, stream, li]).generate_state(1)[0])))
            seeds = np.random.SeedSequence([s.seed, stream, li, 1]).generate_state(s.episodes)
            pairs[layout] = 0
            bar = tqdm(total=s.episodes * s.steps, desc=f"collecting sphero on {layout}",
                       unit="step", disable=not progress)
            for e in range(s.episodes):
                truth = sim.reset(int(seeds[e]))
                pipeline = CameraPipeline(sim.camera_info(), estimator=estimator)
                action = np.zeros(spec.nu)
                have_state = False
                for k in range(s.steps + 1):
                    stamp = _stamp(frame)
                    image = sim.render() if k == 0 else sim.last_frames[-1][1]
                    est = pipeline.frame(stamp, image)
                    writer.truth(stamp, truth)
                    if est is not None:
                        writer.odometry(stamp, est, odom_spec)
                        writer.env(stamp, labeler.label(est[0], est[1]).env_factors)
                        sq_err.append(float(np.sum((est[:2] - truth[:2]) ** 2)))
                        pairs[layout] += int(have_state)
                    else:
                        lost += 1
                    have_state = est is not None
                    if k == s.steps:
                        break
                    if est is not None:
                        step = driver.act(stamp, state_from_pose_velocity(*est[:5]))
                        action = step.action
                        returning += int(step.returning)
                    applied = writer.command(stamp, action)
                    truth = sim.step(applied, render_frames=FRAMES_PER_STEP)
                    for i, (_, img) in enumerate(sim.last_frames[:-1]):
                        pipeline.frame(_stamp(frame + i + 1), img)   # fills the buffer
                    frame += FRAMES_PER_STEP
                    bar.update()
                frame += gap_frames
            bar.close()
            sim.close()
    rmse = float(np.sqrt(np.mean(sq_err))) if sq_err else float("nan")
    return CollectReport(Path(out_path), pairs, lost, returning, rmse)
