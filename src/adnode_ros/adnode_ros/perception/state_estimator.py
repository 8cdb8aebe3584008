"""Finite-difference state estimator without ROS: tracked poses -> one state per control step.

docs/architecture.md, "Frames, messages and rates":

* A pose stamped ``stamp_ns`` is frame k = round(stamp_ns·fps/10⁹). In ``stamp`` mode (simulation
  and replay) the estimator publishes for frame k when k ≡ 0 (mod n), n = round(dt·fps) (2 at
  50 fps with dt = 0.04 s); in ``live`` mode it publishes on every n-th frame received since the
  episode started. Other frames only fill the buffer, and a lost pose leaves its step without a
  state and never shifts later steps.
* Velocity uses the pose two frames earlier: v_k = (p_k − p_{k−2}) / (2Δt) with Δt = 1/fps, and
  ω_k = wrap(θ_k − θ_{k−2}) / (2Δt). When frame k−2 was lost it uses the latest earlier frame of
  the episode instead, over its true frame distance (counted in ``velocity_fallback``). In
  ``live`` mode "two frames earlier" means two received frames and the divisor is their true
  stamp difference, since a live camera's stamps jitter.
* At an episode's first frame the velocity is zero (simulated episodes start at rest). A stamp
  gap > 3·dt starts an episode: the buffer is cleared.
* A stamp older than the newest one is rejected (out of order); a stamp seen before is a
  lock-step re-publish: the stored state for that stamp, if any, is returned again and nothing is
  added to the buffer.

The state is the diff-drive layout [x, y, θ, ẋ, ẏ, ω] (m, rad, m/s, rad/s; world frame).
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass

import numpy as np

from adnode_ros.robots.diffdrive import DT
from adnode_ros.robots.frames import wrap_angle
from adnode_ros.settings import setting
from adnode_ros.stamps import EPISODE_GAP_STEPS, NS_PER_S

#: The velocity looks this many frames back ("the position two frames earlier").
VELOCITY_SPAN_FRAMES = 2
STATE_DIM = 6

EVENT_PUBLISHED = "published"
EVENT_REPUBLISHED = "republished"
EVENT_BUFFERED = "buffered"
EVENT_REPEAT_WITHOUT_STATE = "repeat_without_state"
EVENT_OUT_OF_ORDER = "out_of_order"
EVENT_NON_FINITE = "non_finite"
#: Every event ``StateEstimator.add_pose`` reports, in the order diagnostics list them.
EVENTS = (EVENT_PUBLISHED, EVENT_REPUBLISHED, EVENT_BUFFERED, EVENT_REPEAT_WITHOUT_STATE,
          EVENT_OUT_OF_ORDER, EVENT_NON_FINITE)
MODES = ("stamp", "live")


@dataclass(frozen=True)
class StateEstimatorSettings:
    """Settings of the state estimator (ROS parameters of ``state_estimator``)."""

    fps: float = setting(50.0, "camera frame rate, frames/s (Δt = 1/fps)")
    control_dt_s: float = setting(DT, "control period dt, s; one state every round(dt·fps) "
                                  "frames, and a stamp gap > 3·dt starts an episode")
    mode: str = setting("stamp", "stamp: publish frames k ≡ 0 (mod n), k from the stamp "
                        "(simulation, replay) | live: every n-th received frame")
    buffer_frames: int = setting(8, "frames kept for the finite differences (>= 3)")
    stored_states: int = setting(32, "published states kept to answer repeated stamps")

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.fps <= 0 or self.control_dt_s <= 0:
            raise ValueError("fps and control_dt_s must be > 0")
        if self.frames_per_step < 1:
            raise ValueError(f"control_dt_s {self.control_dt_s} s at {self.fps} fps is less "
                             "than one frame per step")
        if self.buffer_frames <= VELOCITY_SPAN_FRAMES or self.stored_states < 1:
            raise ValueError(f"buffer_frames must be > {VELOCITY_SPAN_FRAMES} and "
                             "stored_states >= 1")

    @property
    def frames_per_step(self) -> int:
        """n = round(dt·fps): frames per control step (2 at 50 fps, 4 at 60 fps / 15 Hz)."""
        return round(self.control_dt_s * self.fps)


@dataclass(frozen=True)
class Estimate:
    """A state [6] [x, y, θ, ẋ, ẏ, ω] for the pose stamped ``stamp_ns`` (ns)."""

    stamp_ns: int
    state: np.ndarray


@dataclass(frozen=True)
class _Frame:
    stamp_ns: int
    index: int
    pose: np.ndarray  # [x, y, θ]


class StateEstimator:
    """Turns tracked poses into one state per control step (module docstring)."""

    def __init__(self, settings: StateEstimatorSettings | None = None) -> None:
        self.settings = settings or StateEstimatorSettings()
        self._frames: deque[_Frame] = deque(maxlen=self.settings.buffer_frames)
        self._seen: deque[int] = deque(maxlen=self.settings.buffer_frames)
        self._stored: OrderedDict[int, np.ndarray] = OrderedDict()
        self._latest_ns: int | None = None
        self._received_in_episode = 0
        self.episodes = 0
        self.velocity_fallbacks = 0

    def frame_index(self, stamp_ns: int) -> int:
        """Frame index k = round(stamp_ns·fps/10⁹) of a stamp (ns)."""
        return round(int(stamp_ns) * self.settings.fps / NS_PER_S)

    def add_pose(self, stamp_ns: int, x: float, y: float, theta: float
                 ) -> tuple[Estimate | None, str]:
        """Feed the pose of one frame (m, m, rad) stamped ``stamp_ns`` (ns).

        Returns (the state to publish or None, the ``EVENT_*`` that happened).
        """
        stamp_ns = int(stamp_ns)
        pose = np.array([x, y, theta], dtype=float)
        if stamp_ns in self._seen:
            stored = self._stored.get(stamp_ns)
            if stored is None:
                return None, EVENT_REPEAT_WITHOUT_STATE
            return Estimate(stamp_ns, stored.copy()), EVENT_REPUBLISHED
        if self._latest_ns is not None and stamp_ns < self._latest_ns:
            return None, EVENT_OUT_OF_ORDER
        if not np.all(np.isfinite(pose)):
            return None, EVENT_NON_FINITE
        gap_ns = EPISODE_GAP_STEPS * self.settings.control_dt_s * NS_PER_S
        if self._latest_ns is None or stamp_ns - self._latest_ns > gap_ns:
            self._start_episode()
        self._latest_ns = stamp_ns
        self._seen.append(stamp_ns)
        live = self.settings.mode == "live"
        index = self._received_in_episode if live else self.frame_index(stamp_ns)
        frame = _Frame(stamp_ns, index, pose)
        due = (self._received_in_episode if live else index) \
            % self.settings.frames_per_step == 0
        self._received_in_episode += 1
        state = self._state(frame) if due else None
        self._frames.append(frame)
        if state is None:
            return None, EVENT_BUFFERED
        self._stored[stamp_ns] = state
        while len(self._stored) > self.settings.stored_states:
            self._stored.popitem(last=False)
        return Estimate(stamp_ns, state.copy()), EVENT_PUBLISHED

    def _start_episode(self) -> None:
        self._frames.clear()
        self._received_in_episode = 0
        self.episodes += 1

    def _state(self, frame: _Frame) -> np.ndarray:
        """[x, y, θ, ẋ, ẏ, ω] at ``frame`` from the buffered frames before it."""
        state = np.zeros(STATE_DIM)
        state[:3] = frame.pose
        earlier = [f for f in self._frames if f.index < frame.index]
        if not earlier:  # the episode's first frame: at rest
            return state
        wanted = frame.index - VELOCITY_SPAN_FRAMES
        ref = next((f for f in earlier if f.index == wanted), None)
        if ref is None:
            ref = earlier[-1]
            self.velocity_fallbacks += 1
        if self.settings.mode == "live":
            span_s = (frame.stamp_ns - ref.stamp_ns) / NS_PER_S
        else:
            span_s = (frame.index - ref.index) * (1.0 / self.settings.fps)
        state[3:5] = (frame.pose[:2] - ref.pose[:2]) / span_s
        state[5] = wrap_angle(frame.pose[2] - ref.pose[2]) / span_s
        return state
