"""MuJoCo differential-drive simulator with friction fields and an overhead camera (no ROS).

The model is ``sim/assets/diffdrive.xml``: a torque-driven two-wheel robot whose wheels' friction
(sliding, torsional, rolling) is written every control step from a friction field at each
wheel's position. The action [u_forward (m/s), u_turn] goes through the paper's low-level PID
(``robots.diffdrive.PIDGains``) to wheel torques, held over the MuJoCo substeps of one control
period. State [x, y, θ, ẋ, ẏ, ω] is the body frame "base" in the world (arena) frame.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from importlib import resources

import numpy as np

from adnode_ros.robots.diffdrive import DT, SPEC, PIDGains
from adnode_ros.robots.frames import quat_wxyz_to_rotmat
from adnode_ros.sim.friction_fields import FrictionField, make_field

# Headless rendering: MuJoCo picks its GL backend when first imported anywhere in the process.
os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco

#: Height (m) of the top faces of the two coloured discs above the floor (robot at rest).
PATCH_HEIGHT = 0.082
#: Distance (m) between the front (red) and rear (blue) disc centres along the heading.
PATCH_SEPARATION = 0.1
#: Disc diameter (m).
PATCH_DIAMETER = 0.04
#: Wheel radius (m) and distance between the wheel centres (m), as in the MJCF.
WHEEL_RADIUS = 0.05
TRACK_WIDTH = 0.18
#: Floor tiles that show the friction field: side (m) and colours (RGBA) at t = 0 and t = 1.
TILE_SIZE = 0.25
TILE_HEIGHT = 0.0005
TILE_RGBA_NON_SLIPPERY = np.array([0.78, 0.70, 0.55, 1.0])
TILE_RGBA_SLIPPERY = np.array([0.70, 0.85, 0.88, 1.0])
#: Arena half-size (m); the tiles cover [-ARENA_HALF, ARENA_HALF]².
ARENA_HALF = 1.0
#: Zero-torque settling time (s) used once to find the robot's resting height.
SETTLE_TIME = 0.5
_CAMERA = "overhead"
_WHEELS = ("left_wheel", "right_wheel")
_PATCHES = ("patch_front", "patch_rear")


def _build_model(floor: Callable[[mujoco.MjSpec], None] | None = None,
                 timestep: float | None = None) -> mujoco.MjModel:
    """Compile the MJCF with the floor tiles added (visual only, contype/conaffinity 0), or
    with what ``floor(spec)`` adds instead; ``timestep`` (s) replaces the MJCF's."""
    xml = resources.files("adnode_ros.sim").joinpath("assets/diffdrive.xml").read_text()
    spec = mujoco.MjSpec.from_string(xml)
    if timestep is not None:
        spec.option.timestep = float(timestep)
    if floor is not None:
        floor(spec)
        return spec.compile()
    n = round(2 * ARENA_HALF / TILE_SIZE)
    centres = -ARENA_HALF + TILE_SIZE * (np.arange(n) + 0.5)
    for i, cx in enumerate(centres):
        for j, cy in enumerate(centres):
            spec.worldbody.add_geom(
                name=f"tile_{i}_{j}", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[TILE_SIZE / 2, TILE_SIZE / 2, TILE_HEIGHT / 2],
                pos=[cx, cy, TILE_HEIGHT / 2], contype=0, conaffinity=0, mass=0.0,
                rgba=TILE_RGBA_NON_SLIPPERY)
    return spec.compile()


class DiffDriveSim:
    """Differential-drive robot on a friction field (implements ``sim.base.Simulator``).

    Args:
        field: a field name for ``friction_fields.make_field`` or a field object.
        seed: seed of the first episode (``reset`` takes a new one).
        camera: build the offscreen renderer for ``render`` / ``step(render_frames=n)``.
        width, height: image size (px).
        fps: camera frame rate (Hz); ``frames_per_step`` = round(dt·fps).
        gains: the low-level PID gains (default ``PIDGains()``).
        dt: control period (s; default 0.04, the Sphero stand-in runs 4/60).
        timestep: MuJoCo timestep (s) replacing the MJCF's 0.002; it must divide ``dt``.
        floor: adds the floor's visual geoms to the model spec instead of the friction tiles
            (the Sphero stand-in's table and paper patches).
    """

    spec = SPEC
    dt = DT

    def __init__(self, field: str | FrictionField = "non_slippery", seed: int = 0,
                 camera: bool = False, width: int = 640, height: int = 480, fps: float = 50.0,
                 gains: PIDGains | None = None, dt: float = DT, timestep: float | None = None,
                 floor: Callable[[mujoco.MjSpec], None] | None = None) -> None:
        self.dt = float(dt)
        self.field = make_field(field) if isinstance(field, str) else field
        self.gains = PIDGains() if gains is None else gains
        self.fps = float(fps)
        self.width, self.height = int(width), int(height)
        self.model = _build_model(floor, timestep)
        self.data = mujoco.MjData(self.model)
        self.n_substeps = round(self.dt / self.model.opt.timestep)
        if not np.isclose(self.n_substeps * self.model.opt.timestep, self.dt):
            raise ValueError("the MJCF timestep must divide the control period")
        self._wheel_geoms = [self.model.geom(n).id for n in _WHEELS]
        self._wheel_bodies = [self.model.body(n).id for n in _WHEELS]
        self._patch_geoms = [self.model.geom(n).id for n in _PATCHES]
        self._tile_geoms = np.array([g for g in range(self.model.ngeom)
                                     if self.model.geom(g).name.startswith("tile_")], dtype=int)
        self._tile_xy = self.model.geom_pos[self._tile_geoms, :2].copy()
        self._wheel_dofs = [self.model.jnt_dofadr[self.model.joint(n).id] for n in _WHEELS]
        self._rest_z = self._settle_height()
        self._renderer: mujoco.Renderer | None = None
        self._cam_id = self.model.camera(_CAMERA).id
        if camera:
            self.model.vis.global_.offwidth = self.width
            self.model.vis.global_.offheight = self.height
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        self.last_frames: list[tuple[float, np.ndarray]] = []
        self.reset(seed)

    # ----------------------------------------------------------------- episode
    def _settle_height(self) -> float:
        """Height (m) of the base origin once the robot rests on the floor with zero torque."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_step(self.model, self.data, round(SETTLE_TIME / self.model.opt.timestep))
        return float(self.data.qpos[2])

    def reset(self, seed: int, initial_state: np.ndarray | None = None) -> np.ndarray:
        """Start an episode: pose [x, y, θ] (m, rad), or a full state [6]; at rest otherwise.

        Resets sim time to 0, the PID's integrator and the field's random draws (from ``seed``).
        Returns the state [6].
        """
        s = np.zeros(6) if initial_state is None else np.asarray(initial_state, dtype=float)
        if s.shape not in ((3,), (6,)) or not np.all(np.isfinite(s)):
            raise ValueError(f"initial_state must be a finite [x, y, θ] or [6] state, got {s}")
        x, y, th = s[:3]
        vx, vy, w = s[3:] if s.shape == (6,) else (0.0, 0.0, 0.0)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = [x, y, self._rest_z]
        self.data.qpos[3:7] = [np.cos(th / 2), 0.0, 0.0, np.sin(th / 2)]
        self.data.qvel[:3] = [vx, vy, 0.0]
        self.data.qvel[5] = w
        v_forward = np.cos(th) * vx + np.sin(th) * vy
        half_track_w = w * TRACK_WIDTH / 2
        self.data.qvel[self._wheel_dofs] = [(v_forward - half_track_w) / WHEEL_RADIUS,
                                            (v_forward + half_track_w) / WHEEL_RADIUS]
        mujoco.mj_forward(self.model, self.data)
        self.seed = int(seed)
        self.field.reset(self.seed)
        self._step_index = 0
        self._substep_index = 0
        self._integral = 0.0
        self._prev_turn = 0.0
        self.last_frames = []
        self._apply_friction()
        return self.state

    @property
    def state(self) -> np.ndarray:
        """[x, y, θ, ẋ, ẏ, ω] (m, rad, m/s, rad/s), world frame."""
        q, v = self.data.qpos, self.data.qvel
        th = np.arctan2(2 * (q[3] * q[6] + q[4] * q[5]), 1 - 2 * (q[5] ** 2 + q[6] ** 2))
        omega_world = quat_wxyz_to_rotmat(q[3:7]) @ v[3:6]
        return np.array([q[0], q[1], th, v[0], v[1], omega_world[2]])

    @property
    def time(self) -> float:
        """Sim time (s) since the last reset."""
        return self._substep_index * self.model.opt.timestep

    @property
    def step_index(self) -> int:
        """Control steps since the last reset."""
        return self._step_index

    @property
    def frames_per_step(self) -> int:
        """Camera frames per control step at ``fps`` (2 at 50 fps)."""
        return round(self.dt * self.fps)

    # ---------------------------------------------------------------- friction
    def _wheel_xy(self) -> np.ndarray:
        """Wheel centres' floor positions [2 (left, right), 2] (m)."""
        return self.data.xpos[self._wheel_bodies, :2]

    def _apply_friction(self) -> None:
        """Write both wheels' friction rows from the field for the coming control step."""
        fr = self.field.friction_at(self._wheel_xy(), self._step_index)
        self.model.geom_friction[self._wheel_geoms] = fr

    def env_factors(self) -> np.ndarray:
        """[left sliding, torsional, rolling, right …] applied during the coming step [6]."""
        return self.model.geom_friction[self._wheel_geoms].reshape(-1).copy()

    # ----------------------------------------------------------------- control
    def wheel_torques(self, action: np.ndarray) -> np.ndarray:
        """PID torques [left, right] (N·m) for a clipped action; updates the integrator.

        Velocity PI on e_v = u_forward − v (v: forward body speed) plus the heading PD on
        u_turn, signed so that positive u_turn turns counter-clockwise (right wheel +).
        """
        g = self.gains
        u_forward, u_turn = action
        x_state = self.state
        v = np.cos(x_state[2]) * x_state[3] + np.sin(x_state[2]) * x_state[4]
        e_v = u_forward - v
        self._integral = float(np.clip(self._integral + e_v * self.dt,
                                       -g.integral_limit, g.integral_limit))
        common = g.kp_v * e_v + g.ki_v * self._integral
        turn = g.kp_h * u_turn + g.kd_h * (u_turn - self._prev_turn) / self.dt
        self._prev_turn = float(u_turn)
        return np.clip([common - turn, common + turn], -g.torque_limit, g.torque_limit)

    def step(self, action: np.ndarray, render_frames: int = 0) -> np.ndarray:
        """Advance one control period (``dt``, 0.04 s) under ``action`` [u_forward, u_turn].

        The action is clipped to the bounds (NaN/Inf raises ValueError). With
        ``render_frames`` = n > 0, renders n frames evenly within the step, the last at its end,
        into ``last_frames`` as (sim time s, BGR uint8 [H, W, 3]). Returns the state [6].
        """
        a = self.spec.clip_action(action)
        if render_frames and self._renderer is None:
            raise ValueError("render_frames needs DiffDriveSim(camera=True)")
        self.data.ctrl[:] = self.wheel_torques(a)
        frame_at = {round((i + 1) * self.n_substeps / render_frames)
                    for i in range(render_frames)} if render_frames else set()
        self.last_frames = []
        done = 0
        for k in sorted(frame_at | {self.n_substeps}):   # MuJoCo steps up to each frame
            if k > done:
                mujoco.mj_step(self.model, self.data, k - done)
                self._substep_index += k - done
                done = k
            if k in frame_at:
                self.last_frames.append((self.time, self.render()))
        self._step_index += 1
        self._apply_friction()
        return self.state

    # ------------------------------------------------------------------ camera
    def _paint_floor(self) -> None:
        """Colour the floor tiles by the field's t at their centres for the current step."""
        if self._tile_geoms.size == 0:
            return
        t = np.asarray(self.field.t_at(self._tile_xy, self._step_index))[:, None]
        self.model.geom_rgba[self._tile_geoms] = (TILE_RGBA_NON_SLIPPERY + t * (
            TILE_RGBA_SLIPPERY - TILE_RGBA_NON_SLIPPERY))

    def render(self) -> np.ndarray:
        """The overhead camera's view of the current state, BGR uint8 [H, W, 3]."""
        if self._renderer is None:
            raise ValueError("render needs DiffDriveSim(camera=True)")
        self._paint_floor()
        self._renderer.update_scene(self.data, camera=self._cam_id)
        rgb = self._renderer.render()
        return np.ascontiguousarray(rgb[..., ::-1])

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position [3] (m) and world-from-camera rotation [3, 3] in the ROS optical
        convention (z forward, x right, y down)."""
        pos = self.model.cam_pos[self._cam_id].copy()
        r_mj = quat_wxyz_to_rotmat(self.model.cam_quat[self._cam_id])
        # MuJoCo cameras look along −z with y up; the optical frame flips y and z.
        return pos, r_mj @ np.diag([1.0, -1.0, -1.0])

    def camera_info(self) -> dict:
        """Pinhole model of the overhead camera (sensor_msgs/CameraInfo fields).

        Returns width, height, K [9] and P [12] (row-major, pixel centres at integer
        coordinates), D [5] (zeros, plumb_bob), ``position`` [3] (m) and ``rotation`` [9]
        (world-from-camera, row-major, optical convention).
        """
        fovy = np.deg2rad(self.model.cam_fovy[self._cam_id])
        f = self.height / 2 / np.tan(fovy / 2)
        cx, cy = (self.width - 1) / 2, (self.height - 1) / 2
        pos, rot = self.camera_pose()
        return {
            "width": self.width, "height": self.height,
            "K": [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
            "D": [0.0] * 5, "distortion_model": "plumb_bob",
            "P": [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            "position": pos.tolist(), "rotation": rot.reshape(-1).tolist(),
        }

    def project(self, world_xyz: np.ndarray) -> tuple[float, float]:
        """Pixel coordinates (u right, v down; px) of a world point [3] (m)."""
        info = self.camera_info()
        pos, rot = np.array(info["position"]), np.array(info["rotation"]).reshape(3, 3)
        p_cam = rot.T @ (np.asarray(world_xyz, dtype=float) - pos)
        k = np.array(info["K"]).reshape(3, 3)
        uvw = k @ p_cam
        return float(uvw[0] / uvw[2]), float(uvw[1] / uvw[2])

    def patch_positions(self) -> np.ndarray:
        """World positions [2 (front, rear), 3] (m) of the discs' top-face centres."""
        half_thickness = self.model.geom_size[self._patch_geoms, 1]
        pos = self.data.geom_xpos[self._patch_geoms].copy()
        pos[:, 2] += half_thickness
        return pos

    def close(self) -> None:
        """Release the renderer's GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
