"""The Sphero BOLT stand-in: the MuJoCo diff-drive robot run as a Sphero (no ROS).

What it shares with the real set-up (paper Section 6, docs/architecture.md): 15 Hz control on a 60
fps
overhead camera (a command every 4 frames, dt = 4/60 s), two LED patches (the diff-drive's red
front and blue rear discs), a pool-table-sized surface with paper patches from a texture layout
file (``robots.sphero.read_layout``), the Sphero command mapping and the Sphero state layout
[x, y, cos θ, sin θ, ẋ, ẏ, ω].

Command path: the action [u_forward, u_turn] becomes a Sphero roll command exactly as the
driver sends it (the driver's own ``hardware.sphero_commands.SpheroCommandMapper``: speed byte,
integer heading from a float one, reverse flag; u_turn relative to the robot's heading at the
command, as the driver measures it from /robot/odom); the stand-in turns it back into a velocity
set-point (speed/255 · ``FULL_SPEED_M_S``, negative when reversing) and the wrapped error
between the sent heading and the robot's yaw (heading 0 faces +x of odom), which drive
the diff-drive's low-level PID (the heading error, times ``HEADING_GAIN``, clipped to [−1, 1], is
the input of its heading terms). Like the Sphero's firmware, it closes the heading loop itself,
and faster than the 15 Hz commands: the PID runs once per camera frame (``FIRMWARE_STEPS`` = 4
per control step, 60 Hz), so steering toward a heading 45° away (u_turn = the remaining error
each step) is 89 % done after 3 steps (0.2 s) without overshoot on the table (faster PID gains
overshot by half: the chassis' yaw inertia and wheel damping bound the turn rate, measured).

Textures (how a rolling robot on loose paper differs from one on the felt, chosen before any
Table 4 run): the felt gives the drive grip (sliding friction 0.5); a paper sheet lies loose on
the felt, so the traction the shell gets is bounded by the sheet sliding on the cloth, far below
the felt's — the stand-in's paper contact is 0.1 (``STANDIN_SLIDING``), with the diff-drive's
non-slippery torsional and rolling terms (0.005, 0) on every texture. The privileged label stays
the texture's *assigned* coefficient (``robots.sphero.ASSIGNED_FRICTION``: table 0.5, paper 0.2:
labels, not measurements, as in the paper); a texture the stand-in has no contact for uses its
label. The firmware's speed loop is stiff, as the Sphero's own is (it reaches a commanded speed
within a few frames on good grip): velocity gains kp 4, ki 8, wheel torque up to 6 N·m
(``STANDIN_GAINS``), so a speed change asks for more traction than paper gives. Measured (one
turn-and-drive sequence from rest at (−1, 0), facing +x, steering toward 45° after 10 steps;
``tests/unit/test_sim_sphero.py``): on the table the robot reaches 0.46 m/s in 2 steps and is
0.30 m from its start after 10, then passes 40° in 3 steps (46° at most) and stops within a few
(0.07 m/s 6 steps after the stop command); on paper the wheels slip: 0.10 m/s after 2 steps,
0.17 m from the start after 10 (43 % less), 40° takes 10 steps and the heading overshoots to
71°, and the robot slides on (0.37 m/s 6 steps after the stop); the end points lie 0.17 m apart.
"""

from __future__ import annotations

import math

import numpy as np

from adnode_ros.hardware.sphero_commands import FULL_SPEED, RollCommand, SpheroCommandMapper
from adnode_ros.robots.diffdrive import NON_SLIPPERY, PIDGains
from adnode_ros.robots.frames import wrap_angle
from adnode_ros.robots.sphero import (
    CAMERA_FPS,
    DT,
    SPEC,
    TextureLayout,
    heading_deg_to_yaw,
    read_layout,
    yaw_to_heading_deg,
)
from adnode_ros.sim.diffdrive import DiffDriveSim, mujoco  # sets MUJOCO_GL before the import

#: Speed (m/s) of speed byte 255 in the stand-in.
FULL_SPEED_M_S = 1.0
#: MuJoCo timestep (s): 10 substeps per camera frame, 40 per control step.
TIMESTEP = 1.0 / 600.0
#: The stand-in's "firmware" (the diff-drive PID on the heading error) runs this many times per
#: control step: at 60 Hz, once per camera frame, as the Sphero's own loop runs faster than 15 Hz.
FIRMWARE_STEPS = 4
FIRMWARE_DT = DT / FIRMWARE_STEPS
#: Heading error (rad) -> input of the PID's heading terms (1/rad), clipped to [−1, 1].
HEADING_GAIN = 2.0
#: The stand-in's PID gains: the diff-drive's heading terms (faster ones overshoot: the chassis'
#: yaw inertia and wheel damping bound the turn rate) and a stiff speed loop (module docstring).
STANDIN_GAINS = PIDGains(kp_v=4.0, ki_v=8.0, torque_limit=6.0)
#: Torsional and rolling wheel friction on every texture (the diff-drive's non-slippery terms).
TORSIONAL_ROLLING = (NON_SLIPPERY[1], NON_SLIPPERY[2])
#: Sliding friction of the wheels' contact per texture (module docstring): the felt's grip, and
#: loose paper that slides on the felt.
STANDIN_SLIDING = {"table": 0.5, "paper": 0.1}
#: Visual colours (RGBA) of the table felt, paper and any other texture.
TEXTURE_RGBA = {"table": (0.10, 0.42, 0.22, 1.0), "paper": (0.95, 0.95, 0.92, 1.0)}
OTHER_TEXTURE_RGBA = (0.6, 0.6, 0.6, 1.0)
#: Random starts lie at least this far (m) inside the table's edges.
START_MARGIN_M = 0.3
#: Thickness (m) of the visual table and patch boxes (visual only; the robot rolls on the floor).
SURFACE_THICKNESS = 0.0005


def standin_friction(layout: TextureLayout) -> dict[str, tuple[float, float, float]]:
    """Texture -> wheel friction triplet (sliding: :data:`STANDIN_SLIDING`, else the assigned
    coefficient; torsional, rolling) of every texture of ``layout``."""
    return {t: (float(STANDIN_SLIDING.get(t, mu)), *TORSIONAL_ROLLING)
            for t, mu in layout.friction.items()}


class LayoutFrictionField:
    """Friction field of a texture layout (``sim.friction_fields.FrictionField``): the triplet of
    the texture under each wheel; ``t_at`` is 0 on the background and 1 elsewhere."""

    def __init__(self, layout: TextureLayout,
                 friction: dict[str, tuple[float, float, float]] | None = None) -> None:
        table = standin_friction(layout) if friction is None else dict(friction)
        missing = [t for t in layout.textures if t not in table]
        if missing:
            raise ValueError(f"layout {layout.name!r}: no wheel friction for texture(s) "
                             f"{', '.join(missing)}; known: {', '.join(table)}")
        self.layout = layout
        self.name = layout.name
        self._triplets = np.array([table[t] for t in layout.textures], dtype=float)

    def reset(self, seed: int) -> None:
        """Start an episode (the layout does not change)."""

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        t = (self.layout.texture_index(xy) > 0).astype(float)
        return float(t) if np.ndim(xy) == 1 else t

    def friction_at(self, xy: np.ndarray, step: int) -> np.ndarray:
        """Friction triplets [..., 3] at xy [..., 2] (m)."""
        return self._triplets[self.layout.texture_index(xy)]


def _floor_builder(layout: TextureLayout):
    """Adds the table and its patches to a model spec as visual boxes (no contacts)."""

    def build(spec: mujoco.MjSpec) -> None:
        boxes = [("table", layout.background, layout.table)] + [
            (f"patch_{i}", p.texture, p.rect) for i, p in enumerate(layout.patches)]
        for k, (name, texture, rect) in enumerate(boxes):
            (cx, cy), (sx, sy) = rect.centre, rect.size
            spec.worldbody.add_geom(
                name=f"surface_{name}", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[sx / 2, sy / 2, SURFACE_THICKNESS / 2],
                pos=[cx, cy, SURFACE_THICKNESS * (k + 0.5)], contype=0, conaffinity=0,
                mass=0.0, rgba=TEXTURE_RGBA.get(texture, OTHER_TEXTURE_RGBA))

    return build


class SpheroSim:
    """The Sphero stand-in (implements ``sim.base.Simulator``; see module docstring).

    Args:
        layout: a :class:`TextureLayout`, or a layout file / name in config/sphero_layouts.
        seed: seed of the first episode.
        camera, width, height: render the overhead camera (px).
        fps: camera rate (60 frames/s: 4 per control step).
        gains: the diff-drive PID gains.
        friction: texture -> wheel friction triplet (default :func:`standin_friction`).
        random_start: ``reset`` without an initial state starts at a pose drawn from its seed,
            ``START_MARGIN_M`` inside the table's edges (else at the origin facing +x).
    """

    spec = SPEC
    dt = DT

    def __init__(self, layout: TextureLayout | str = "bare_table", seed: int = 0,
                 camera: bool = False, width: int = 640, height: int = 480,
                 fps: float = CAMERA_FPS, gains: PIDGains | None = None,
                 friction: dict[str, tuple[float, float, float]] | None = None,
                 random_start: bool = False) -> None:
        self.layout = read_layout(layout) if isinstance(layout, str) else layout
        self.random_start = bool(random_start)
        self.field = LayoutFrictionField(self.layout, friction)
        frames = fps * FIRMWARE_DT
        if camera and abs(frames - round(frames)) > 1e-9:
            raise ValueError(f"fps {fps} must give a whole number of frames per firmware step "
                             f"({FIRMWARE_DT:.6g} s): 60, 120, …")
        self.inner = DiffDriveSim(field=self.field, seed=seed, camera=camera, width=width,
                                  height=height, fps=fps,
                                  gains=STANDIN_GAINS if gains is None else gains,
                                  dt=FIRMWARE_DT, timestep=TIMESTEP,
                                  floor=_floor_builder(self.layout))
        self._frames: list[tuple[float, np.ndarray]] = []
        self.mapper = SpheroCommandMapper()
        self.last_command: RollCommand | None = None
        self.reset(seed)

    # ----------------------------------------------------------------- episode
    def reset(self, seed: int, initial_state: np.ndarray | None = None) -> np.ndarray:
        """Start an episode at a pose [x, y, θ] (m, rad) or a Sphero state [7]; without one
        at rest at the origin facing +x, or with ``random_start`` at :meth:`start_pose`. The
        commanded heading starts at the robot's own."""
        if initial_state is None:
            s = self.start_pose(seed) if self.random_start else np.zeros(3)
        else:
            s = np.asarray(initial_state, dtype=float)
        if s.shape not in ((3,), (SPEC.nx,)) or not np.all(np.isfinite(s)):
            raise ValueError(f"initial_state must be a finite [x, y, θ] or a Sphero state "
                             f"[{SPEC.nx}] {SPEC.state_labels}, got {s}")
        if s.shape == (SPEC.nx,):
            inner = np.array([s[0], s[1], math.atan2(s[3], s[2]), s[4], s[5], s[6]])
        else:
            inner = s
        state = self.inner.reset(seed, inner)
        self.mapper = SpheroCommandMapper(yaw_to_heading_deg(float(state[2])))
        self.last_command = None
        self._frames = []
        return self.state

    def start_pose(self, seed: int) -> np.ndarray:
        """The random start pose [x, y, θ] of episode seed ``seed``: uniform on the table
        ``START_MARGIN_M`` inside its edges, θ uniform in [−π, π)."""
        t = self.layout.table
        rng = np.random.default_rng([int(seed), 0x5E])
        return np.array([rng.uniform(t.x_min + START_MARGIN_M, t.x_max - START_MARGIN_M),
                         rng.uniform(t.y_min + START_MARGIN_M, t.y_max - START_MARGIN_M),
                         rng.uniform(-math.pi, math.pi)])

    @property
    def state(self) -> np.ndarray:
        """[x, y, cos θ, sin θ, ẋ, ẏ, ω] (m, –, –, m/s, rad/s), world frame."""
        x, y, th, vx, vy, omega = self.inner.state
        return np.array([x, y, math.cos(th), math.sin(th), vx, vy, omega])

    @property
    def time(self) -> float:
        return self.inner.time

    @property
    def step_index(self) -> int:
        """Control steps since the last reset."""
        return self.inner.step_index // FIRMWARE_STEPS

    @property
    def frames_per_step(self) -> int:
        """Camera frames per control step (4 at 60 fps)."""
        return self.inner.frames_per_step * FIRMWARE_STEPS

    @property
    def last_frames(self) -> list[tuple[float, np.ndarray]]:
        """The frames of the last ``step`` (sim time s, BGR image), the last at its end."""
        return self._frames

    def env_factors(self) -> np.ndarray:
        """[assigned friction of the texture under the robot's centre] (what texture_labeler
        publishes on hardware)."""
        return np.array([float(self.layout.friction_at(self.inner.state[:2]))])

    def texture(self) -> str:
        """Name of the texture under the robot's centre."""
        return self.layout.texture_at(self.inner.state[:2])

    # ----------------------------------------------------------------- control
    def pid_input(self, cmd: RollCommand) -> np.ndarray:
        """The diff-drive PID input [velocity set-point m/s, heading-term input] that tracks a
        roll command from the robot's current yaw."""
        speed = (-1.0 if cmd.reverse else 1.0) * cmd.speed / FULL_SPEED * FULL_SPEED_M_S
        error = float(wrap_angle(heading_deg_to_yaw(cmd.heading) - self.inner.state[2]))
        return np.array([speed, float(np.clip(HEADING_GAIN * error, -1.0, 1.0))])

    def step(self, action: np.ndarray, render_frames: int = 0) -> np.ndarray:
        """Advance one control period (4/60 s) under ``action`` [u_forward, u_turn] (clipped
        to the bounds; NaN/Inf raises ValueError): one roll command, tracked by the PID for
        ``FIRMWARE_STEPS`` firmware steps. With ``render_frames`` = n > 0 (a multiple of 4),
        renders n frames evenly, the last at the step's end, into ``last_frames``. Returns the
        state [7]."""
        a = self.spec.clip_action(action)
        if render_frames % FIRMWARE_STEPS:
            raise ValueError(f"render_frames must be a multiple of {FIRMWARE_STEPS}, got "
                             f"{render_frames}")
        measured = yaw_to_heading_deg(float(self.inner.state[2]))
        self.last_command = cmd = self.mapper.command(float(a[0]), float(a[1]), measured)
        self._frames = []
        for _ in range(FIRMWARE_STEPS):
            self.inner.step(self.pid_input(cmd),
                            render_frames=render_frames // FIRMWARE_STEPS)
            self._frames += self.inner.last_frames
        return self.state

    # ------------------------------------------------------------------ camera
    def render(self) -> np.ndarray:
        return self.inner.render()

    def camera_info(self) -> dict:
        return self.inner.camera_info()

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.camera_pose()

    def project(self, world_xyz: np.ndarray) -> tuple[float, float]:
        return self.inner.project(world_xyz)

    def patch_positions(self) -> np.ndarray:
        return self.inner.patch_positions()

    def close(self) -> None:
        self.inner.close()
