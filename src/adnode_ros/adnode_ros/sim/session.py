"""A simulation session as the sim bridge runs it, without ROS: episodes in sequence on one
sim-time axis, camera frames with their stamps, and command sanitising.

Sim time never rewinds (docs/architecture.md, "Episodes"): episode e+1 starts ``episode_gap_s``
after
episode e ended. Stamps are integer nanoseconds; a camera frame k is stamped
round(k·10⁹/fps) and every step and episode start falls on a frame (with a camera, stamps are
counted in frames, so the Sphero's 4/60 s steps do not drift from the frame grid).

Lock-step contract (docs/architecture.md, "Lock-step"): every published state is answered by
exactly one
command. The command that answers an episode's final state is not applied; it starts the next
episode instead (so ``advance`` then returns no applied command).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adnode_ros.robots import get_robot
from adnode_ros.settings import setting
from adnode_ros.sim.base import Simulator, make_simulator
from adnode_ros.stamps import NS_PER_S, StalenessWatchdog

#: Platforms whose simulator renders the overhead camera.
CAMERA_ROBOTS = ("diffdrive", "sphero")


@dataclass(frozen=True)
class SimBridgeSettings:
    """Settings of the sim bridge (ROS parameters of the ``sim_bridge`` node)."""

    robot: str = setting("diffdrive", "platform: diffdrive | quadrotor | msd | sphero (the "
                         "diff-drive stand-in of the Sphero BOLT)")
    field: str = setting("non_slippery", "diff-drive friction field: non_slippery | slippery | "
                         "radial | time_varying | quadrants | stripes | checkerboard")
    field_period_steps: int = setting(10, "time-varying field: redraw every k control steps")
    wind: str = setting("constant", "quadrotor wind: constant | sinusoidal | fan | piecewise")
    wind_x: float = setting(0.0, "quadrotor constant wind force along x, N")
    mass: float = setting(5.0, "mass-spring-damper mass, kg (used when mass_regime is empty)")
    mass_regime: str = setting("", "mass-spring-damper regime: standard | moderate | extreme")
    mass_changing: bool = setting(False, "mass-spring-damper: 5 kg, then the regime's mass "
                                  "after 150 steps")
    layout: str = setting("bare_table", "sphero: texture layout YAML (a path, or a name in "
                          "config/sphero_layouts: bare_table | all_paper | layout1 | layout2)")
    random_start: bool = setting(False, "sphero: without initial_state, start each episode at a "
                                 "pose drawn from its seed, 0.3 m inside the table's edges")
    seed: int = setting(0, "seed of episode 0; episode e uses seed + e")
    initial_state: tuple[float, ...] = setting((), "initial state [nx] of every episode; "
                                               "empty = the simulator's default")
    mode: str = setting("lockstep", "lockstep (one step per command) | realtime (1/dt)")
    command_timeout_s: float = setting(0.5, "realtime: hold a command this long (wall s), "
                                       "then apply the safe command")
    lockstep_wait_s: float = setting(1.0, "lockstep: re-publish clock, frames and ground truth "
                                     "every this many wall seconds while waiting")
    wait_for_recorder: bool = setting(False, "publish the first state only once bag_recorder has "
                                      "announced that every recorded topic has a publisher "
                                      "and this bridge's recorded topics have matched it (the "
                                      "first message of every topic is then in the bag)")
    wait_for_subscribers: tuple[str, ...] = setting((), "node names (e.g. goal_monitor): "
                                                    "publish the first state only once each "
                                                    "named node's subscriptions of this "
                                                    "bridge's topics are matched (a node "
                                                    "discovered late misses no step)")
    camera_enabled: bool = setting(True, "diff-drive and sphero: render and publish the overhead "
                                   "camera")
    camera_width: int = setting(640, "camera image width, px")
    camera_height: int = setting(480, "camera image height, px")
    camera_fps: float = setting(50.0, "camera frame rate in sim time, frames/s (the sphero "
                                "runs 60: a command every 4 frames)")
    episode_steps: int = setting(0, "control steps per episode; 0 = one endless episode")
    episodes: int = setting(0, "number of episodes; 0 = no limit")
    episode_gap_s: float = setting(1.0, "sim time between one episode's end and the next start")
    end_off_table: bool = setting(False, "sphero: end the episode when the robot's centre leaves "
                                  "the layout's table (the stand-in has no walls)")

    def __post_init__(self) -> None:
        spec = get_robot(self.robot)
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, got {self.mode!r}")
        if self.initial_state and len(self.initial_state) != spec.nx:
            raise ValueError(f"initial_state needs {spec.nx} values {spec.state_labels} for "
                             f"{self.robot}, got {len(self.initial_state)}")
        if self.camera_fps <= 0 or self.lockstep_wait_s <= 0 or self.command_timeout_s <= 0:
            raise ValueError("camera_fps, lockstep_wait_s and command_timeout_s must be > 0")
        frames = spec.dt * self.camera_fps
        if self.has_camera and abs(frames - round(frames)) > 1e-9:
            raise ValueError(f"camera_fps {self.camera_fps} must give a whole number of frames "
                             f"per control step (dt = {spec.dt:.6g} s)")
        if self.robot == "sphero":
            from adnode_ros.robots.sphero import read_layout
            read_layout(self.layout)  # a LayoutError names the file and the bad entry
        elif self.end_off_table:
            raise ValueError("end_off_table applies to the sphero stand-in (robot: sphero)")
        gap_frames = self.episode_gap_s * self.camera_fps
        if self.has_camera and abs(gap_frames - round(gap_frames)) > 1e-6:
            raise ValueError(f"episode_gap_s {self.episode_gap_s} must be a whole number of "
                             f"camera frames at {self.camera_fps} frames/s")

    @property
    def has_camera(self) -> bool:
        """Whether this robot renders camera frames (the diff-drive and the Sphero stand-in)."""
        return self.robot in CAMERA_ROBOTS and self.camera_enabled

    @property
    def publishes_env_factors(self) -> bool:
        """Whether the bridge publishes /sim/env_factors: not for the Sphero stand-in, whose
        friction label comes from texture_labeler as on hardware (docs/architecture.md)."""
        return self.robot != "sphero"


@dataclass(frozen=True)
class Frame:
    """One rendered camera frame: stamp (ns, sim time) and a BGR image [H, W, 3] uint8."""

    stamp_ns: int
    image: np.ndarray


@dataclass(frozen=True)
class StepOutput:
    """What the bridge publishes for one state: its stamp (ns), the state [nx], the env
    factors [ne], the camera frames that end at this state, and where it is in the run."""

    stamp_ns: int
    state: np.ndarray
    env_factors: np.ndarray
    frames: tuple[Frame, ...]
    episode: int
    episode_step: int
    episode_done: bool


@dataclass(frozen=True)
class AppliedCommand:
    """The action [nu] applied at the state stamped ``stamp_ns``, and why it differs from the
    command received (empty ``note`` when it does not)."""

    stamp_ns: int
    action: np.ndarray
    note: str


def build_simulator(settings: SimBridgeSettings) -> Simulator:
    """The simulator the settings describe."""
    if settings.robot == "diffdrive":
        from adnode_ros.sim.friction_fields import make_field
        field_kw = {"period_steps": settings.field_period_steps} \
            if settings.field == "time_varying" else {}
        return make_simulator("diffdrive", field=make_field(settings.field, **field_kw),
                              seed=settings.seed, camera=settings.has_camera,
                              width=settings.camera_width, height=settings.camera_height,
                              fps=settings.camera_fps)
    if settings.robot == "sphero":
        return make_simulator("sphero", layout=settings.layout, seed=settings.seed,
                              random_start=settings.random_start, camera=settings.has_camera,
                              width=settings.camera_width, height=settings.camera_height,
                              fps=settings.camera_fps)
    if settings.robot == "quadrotor":
        return make_simulator("quadrotor", wind=settings.wind, seed=settings.seed,
                              wind_x=settings.wind_x if settings.wind == "constant" else 0.0)
    if settings.mass_regime:
        return make_simulator("msd", regime=settings.mass_regime,
                              changing=settings.mass_changing, seed=settings.seed)
    return make_simulator("msd", mass=settings.mass, seed=settings.seed)


class SimSession:
    """Runs episodes of one simulator on a single sim-time axis (see module docstring)."""

    def __init__(self, settings: SimBridgeSettings, sim: Simulator | None = None) -> None:
        self.settings = settings
        self.spec = get_robot(settings.robot)
        self.sim = sim if sim is not None else build_simulator(settings)
        self.step_ns = round(self.spec.dt * NS_PER_S)
        self.frames_per_step = round(self.spec.dt * settings.camera_fps) \
            if settings.has_camera else 0
        self.gap_frames = round(settings.episode_gap_s * settings.camera_fps)
        self._episode_start_frame = 0
        self.episode = -1
        self.episode_step = 0
        self._episode_start_ns = 0
        self.current: StepOutput | None = None
        self.finished = False
        #: Realtime: the newest command holds for command_timeout_s (wall), then the safe one.
        self.held: np.ndarray | None = None
        self.watchdog = StalenessWatchdog(settings.command_timeout_s)
        #: Steps applied, commands rejected / clipped, stale /cmd dropped, states re-published.
        self.counts = {"steps": 0, "rejected": 0, "clipped": 0, "stale_dropped": 0,
                       "republished": 0}
        self.last_note = ""

    # -- realtime commands ----------------------------------------------------------------
    def hold(self, command: np.ndarray, now_ns: int) -> None:
        """Realtime: ``command`` arrived at wall time ``now_ns``."""
        self.held = command
        self.watchdog.heard(now_ns)

    def realtime_command(self, now_ns: int) -> np.ndarray:
        """Realtime: what the step at wall time ``now_ns`` applies (the held command, the safe
        action once it is older than ``command_timeout_s``; ``watchdog.expirations`` counts)."""
        if self.watchdog.expired(now_ns):
            self.held = None
        return self.held if self.held is not None else np.array(self.spec.safe_action, float)

    def diagnostics(self) -> dict[str, object]:
        """The counters, the episode and sim time, for /diagnostics."""
        cur = self.current
        return dict(self.counts, safe_timeouts=self.watchdog.expirations,
                    mode=self.settings.mode, robot=self.settings.robot,
                    episode=cur.episode if cur else -1,
                    episode_step=cur.episode_step if cur else -1,
                    sim_time_ns=cur.stamp_ns if cur else 0, last_note=self.last_note)

    # -- episodes -------------------------------------------------------------------------
    def start(self) -> StepOutput:
        """Start the first episode (sim time 0) and return its first state."""
        self.episode = -1
        return self._start_episode(0)

    def frame_stamp_ns(self, frame: int) -> int:
        """Stamp (ns) of camera frame ``frame``: round(frame·10⁹/fps)."""
        return round(frame * NS_PER_S / self.settings.camera_fps)

    def _step_stamp_ns(self, step: int) -> int:
        """Stamp (ns) of step ``step`` of the current episode (on the frame grid with a camera)."""
        if self.frames_per_step:
            return self.frame_stamp_ns(self._episode_start_frame + step * self.frames_per_step)
        return self._episode_start_ns + step * self.step_ns

    def _start_episode(self, start_ns: int, start_frame: int = 0) -> StepOutput:
        self.episode += 1
        self.episode_step = 0
        self._episode_start_ns = start_ns
        self._episode_start_frame = start_frame
        init = np.asarray(self.settings.initial_state, dtype=float) \
            if self.settings.initial_state else None
        state = self.sim.reset(self.settings.seed + self.episode, init)
        frames = (Frame(start_ns, self.sim.render()),) if self.frames_per_step else ()
        self.current = self._output(state, frames)
        return self.current

    def _output(self, state: np.ndarray, frames: tuple[Frame, ...]) -> StepOutput:
        limit = self.settings.episode_steps
        off_table = self.settings.end_off_table and not bool(
            self.sim.layout.on_table(np.asarray(state, dtype=float)[:2]))
        return StepOutput(
            stamp_ns=self._step_stamp_ns(self.episode_step),
            state=np.array(state, dtype=float), env_factors=np.array(self.sim.env_factors()),
            frames=frames, episode=self.episode, episode_step=self.episode_step,
            episode_done=(bool(limit) and self.episode_step >= limit) or off_table)

    # -- commands -------------------------------------------------------------------------
    def sanitize(self, command: np.ndarray) -> tuple[np.ndarray, str]:
        """The action to apply for ``command`` [nu] and the reason it differs: NaN/Inf or a
        wrong size becomes the safe action, out-of-bounds values are clipped."""
        cmd = np.asarray(command, dtype=float)
        try:
            action = self.spec.clip_action(cmd)
        except ValueError as exc:
            return np.array(self.spec.safe_action, dtype=float), f"rejected ({exc}); safe action"
        if not np.array_equal(action, cmd):
            return action, f"clipped {cmd.tolist()} to bounds"
        return action, ""

    def advance(self, command: np.ndarray) -> tuple[AppliedCommand | None, StepOutput | None]:
        """Answer the current state with ``command`` [nu].

        Returns the command as applied (stamped with the state it was applied at) and the next
        state; at an episode's final state, starts the next episode instead and returns
        (None, its first state), or (None, None) when the run is over.
        """
        if self.current is None:
            raise RuntimeError("SimSession.advance before start()")
        if self.finished:
            return None, None
        cur = self.current
        if cur.episode_done:
            if self.settings.episodes and self.episode + 1 >= self.settings.episodes:
                self.finished = True
                return None, None
            if self.frames_per_step:
                frame = self._episode_start_frame + cur.episode_step * self.frames_per_step \
                    + self.gap_frames
                return None, self._start_episode(self.frame_stamp_ns(frame), frame)
            gap_ns = round(self.settings.episode_gap_s * NS_PER_S)
            return None, self._start_episode(cur.stamp_ns + gap_ns)
        action, note = self.sanitize(command)
        self.counts["steps"] += 1
        if note:
            self.counts["rejected" if note.startswith("rejected") else "clipped"] += 1
            self.last_note = note
        state = self.sim.step(action, render_frames=self.frames_per_step) \
            if self.frames_per_step else self.sim.step(action)
        self.episode_step += 1
        frames: tuple[Frame, ...] = ()
        if self.frames_per_step:
            first = self._episode_start_frame + cur.episode_step * self.frames_per_step + 1
            frames = tuple(Frame(self.frame_stamp_ns(first + i), img)
                           for i, (_, img) in enumerate(self.sim.last_frames))
        self.current = self._output(state, frames)
        return AppliedCommand(cur.stamp_ns, action, note), self.current
