"""Sphero BOLT (paper Section 6): state [x, y, cos θ, sin θ, ẋ, ẏ, ω] (m, –, –, m/s, rad/s,
world frame), action [u_forward ∈ [−1, 1] (fraction of full speed), u_turn ∈ [−π/4, π/4] (rad,
steering relative to the measured heading)] as ``/cmd_vel`` carries it (``linear.x``,
``angular.z``), dt = 4/60 s exactly (15 Hz control on a 60 fps overhead camera, a command every
4 frames), M = 5. The yaw rate ω is in the state because the firmware's heading loop responds
to it (a turn under way continues): the state estimator measures it from the camera headings
(``twist.angular.z`` of ``/robot/odom``), as it does for the diff-drive.

The privileged factor is the friction coefficient *assigned* to the texture under the robot
(the paper assigns "relatively accurate friction coefficients for each texture"; they are
labels, not measurements): :data:`ASSIGNED_FRICTION` = table 0.5, paper 0.2. A texture layout
(:class:`TextureLayout`, a YAML file of rectangles) says which texture lies where on the table;
``texture_labeler`` publishes the coefficient under the robot and the sim stand-in
(``sim/sphero.py``) sets its wheel friction from the same file.

Command mapping (docs/architecture.md, "Sphero commands"): speed = round(255·|u_forward|) with
the reverse flag when u_forward < 0; the Sphero heading (degrees, clockwise) = (measured
heading − degrees(u_turn)) mod 360, kept as a float and rounded when sent. The driver and the
sim stand-in share one implementation, ``hardware.sphero_commands.SpheroCommandMapper``; this
module converts between Sphero headings and world yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from adnode_ros.robots.frames import quat_xyzw_to_yaw, wrap_angle, yaw_to_quat_xyzw
from adnode_ros.robots.spec import RobotSpec
from adnode_ros.settings import SettingsError, read_yaml

#: Overhead camera rate (frames/s) and frames per control step; dt = 4/60 s exactly.
CAMERA_FPS = 60.0
FRAMES_PER_STEP = 4
DT = FRAMES_PER_STEP / CAMERA_FPS
#: Bound of u_turn (rad): at most 45° of heading change per control step.
U_TURN_MAX = math.pi / 4
#: Assigned friction coefficient of each texture (labels for Phase 1, not measured values).
ASSIGNED_FRICTION = {"table": 0.5, "paper": 0.2}
#: Texture of the bare table surface.
BACKGROUND_TEXTURE = "table"
ENV_FACTOR_LABELS = ("friction",)
#: Where a layout file's texture patches are looked up when a name is not a path: the source
#: tree's config/sphero_layouts (share/adnode_ros/config/sphero_layouts when installed).
LAYOUT_DIR = "sphero_layouts"


def state_to_odom(state: np.ndarray):
    """State [7] -> (position [3], quaternion xyzw [4], base_link linear [3], angular [3]:
    the yaw rate about z)."""
    x, y, c, s, vx, vy, omega = np.asarray(state, dtype=float)
    th = math.atan2(s, c)
    cn, sn = math.cos(th), math.sin(th)
    lin = np.array([cn * vx + sn * vy, -sn * vx + cn * vy, 0.0])
    return np.array([x, y, 0.0]), yaw_to_quat_xyzw(th), lin, np.array([0.0, 0.0, omega])


def odom_to_state(position, quat_xyzw, lin_body, ang_body) -> np.ndarray:
    """Odometry fields -> state [7] (the inverse of :func:`state_to_odom`)."""
    th = quat_xyzw_to_yaw(np.asarray(quat_xyzw, dtype=float))
    c, s = math.cos(th), math.sin(th)
    vbx, vby = lin_body[0], lin_body[1]
    return np.array([position[0], position[1], c, s, c * vbx - s * vby, s * vbx + c * vby,
                     ang_body[2]])


def state_from_pose_velocity(x: float, y: float, theta: float, vx: float, vy: float,
                             omega: float = 0.0) -> np.ndarray:
    """The state [7] of a pose (m, m, rad), a world-frame velocity (m/s) and a yaw rate
    (rad/s)."""
    return np.array([x, y, math.cos(theta), math.sin(theta), vx, vy, omega], dtype=float)


def heading_of(state: np.ndarray) -> np.ndarray:
    """Heading θ (rad, (−π, π]) of states [..., 7] from their (cos θ, sin θ)."""
    s = np.asarray(state, dtype=float)
    return np.arctan2(s[..., 3], s[..., 2])


# Written out field by field as diffdrive.SPEC is (its dt, factors, history and command fields
# match: the stand-in is the diff-drive robot under the Sphero mapping), so each platform's spec
# reads whole in its own module.
SPEC = RobotSpec(
    name="sphero",
    state_labels=("x", "y", "cos_theta", "sin_theta", "vx", "vy", "omega"),
    action_labels=("u_forward", "u_turn"),
    action_low=(-1.0, -U_TURN_MAX),
    action_high=(1.0, U_TURN_MAX),
    safe_action=(0.0, 0.0),
    dt=DT,
    env_factor_labels=ENV_FACTOR_LABELS,
    history_len=5,
    command_fields=("linear.x", "angular.z"),
    command_topic="/cmd_vel",
    state_to_odom=state_to_odom,
    odom_to_state=odom_to_state,
    invariant_indices=(0, 1),
    planar_velocity=(4, 5, 2),
    heading_vector=(2, 3),
)


# ---------------------------------------------------------------------------------------------
# Sphero headings (the command mapping itself is hardware/sphero_commands.SpheroCommandMapper,
# which the driver and the sim stand-in share)


def heading_deg_to_yaw(heading_deg: float, yaw_at_zero: float = 0.0) -> float:
    """World yaw (rad, [−π, π)) of a Sphero heading (degrees clockwise); ``yaw_at_zero`` is
    the yaw the robot faces at heading 0 (set when the robot is aimed)."""
    return float(wrap_angle(yaw_at_zero - math.radians(heading_deg)))


def yaw_to_heading_deg(yaw: float, yaw_at_zero: float = 0.0) -> float:
    """Sphero heading (degrees clockwise, [0, 360)) that faces world yaw ``yaw`` (rad)."""
    return math.degrees(yaw_at_zero - yaw) % 360.0


# ---------------------------------------------------------------------------------------------
# texture layouts


class LayoutError(SettingsError):
    """A texture layout file is unreadable or malformed; the message names file and entry."""


@dataclass(frozen=True)
class Rectangle:
    """An axis-aligned rectangle in odom (m): x_min < x_max, y_min < y_max."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def __post_init__(self) -> None:
        v = (self.x_min, self.x_max, self.y_min, self.y_max)
        if not all(math.isfinite(c) for c in v) or self.x_min >= self.x_max \
                or self.y_min >= self.y_max:
            raise ValueError(f"rectangle needs finite x_min < x_max and y_min < y_max, got "
                             f"x [{self.x_min}, {self.x_max}], y [{self.y_min}, {self.y_max}]")

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether points xy [..., 2] (m) lie inside, at least ``margin`` m from the edges."""
        p = np.asarray(xy, dtype=float)
        return ((p[..., 0] >= self.x_min + margin) & (p[..., 0] <= self.x_max - margin)
                & (p[..., 1] >= self.y_min + margin) & (p[..., 1] <= self.y_max - margin))

    @property
    def centre(self) -> tuple[float, float]:
        return (self.x_min + self.x_max) / 2, (self.y_min + self.y_max) / 2

    @property
    def size(self) -> tuple[float, float]:
        return self.x_max - self.x_min, self.y_max - self.y_min


@dataclass(frozen=True)
class TexturePatch:
    """A rectangle of one texture lying on the table."""

    texture: str
    rect: Rectangle


@dataclass(frozen=True)
class TextureLayout:
    """Which texture lies where on the table, and each texture's assigned friction.

    Attributes:
        name: layout name (the file's ``name``, else its stem).
        table: the table's playing surface (odom, m); the robot must stay on it.
        friction: texture -> assigned coefficient (defaults :data:`ASSIGNED_FRICTION`).
        patches: texture patches in file order; a later one lies on top of earlier ones.
        background: texture of the table where no patch lies.
    """

    name: str
    table: Rectangle
    friction: dict[str, float] = field(default_factory=lambda: dict(ASSIGNED_FRICTION))
    patches: tuple[TexturePatch, ...] = ()
    background: str = BACKGROUND_TEXTURE

    def __post_init__(self) -> None:
        for tex in [self.background] + [p.texture for p in self.patches]:
            if tex not in self.friction:
                raise ValueError(f"texture {tex!r} has no friction coefficient; known: "
                                 f"{', '.join(sorted(self.friction))}")
        for tex, mu in self.friction.items():
            if not (math.isfinite(mu) and mu > 0):
                raise ValueError(f"friction of texture {tex!r} must be > 0, got {mu}")

    @property
    def textures(self) -> tuple[str, ...]:
        """The textures this layout uses: the background, then the patches' in file order."""
        out = [self.background]
        out += [p.texture for p in self.patches if p.texture not in out]
        return tuple(out)

    def texture_index(self, xy: np.ndarray) -> np.ndarray:
        """Index into :attr:`textures` of the texture under each point xy [..., 2] (int
        array [...]); points off the table get the background's."""
        p = np.asarray(xy, dtype=float)
        idx = np.zeros(p.shape[:-1], dtype=int)
        names = self.textures
        for patch in self.patches:
            idx = np.where(patch.rect.contains(p), names.index(patch.texture), idx)
        return idx

    def texture_at(self, xy: np.ndarray) -> str:
        """Name of the texture under one point xy [2] (m)."""
        return self.textures[int(self.texture_index(np.asarray(xy, dtype=float)[None])[0])]

    def friction_at(self, xy: np.ndarray) -> np.ndarray:
        """Assigned friction coefficient [...] under points xy [..., 2] (m)."""
        mu = np.array([self.friction[t] for t in self.textures])
        return mu[self.texture_index(xy)]

    def on_table(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether points xy [..., 2] lie on the table, ``margin`` m inside its edges."""
        return self.table.contains(xy, margin)


def _rectangle(entry: Any, where: str) -> Rectangle:
    if not isinstance(entry, dict) or set(entry) - {"texture"} != {"x", "y"}:
        raise LayoutError(f"{where}: needs x: [x_min, x_max] and y: [y_min, y_max] (m), "
                          f"got {entry!r}")
    try:
        (x0, x1), (y0, y1) = entry["x"], entry["y"]
        return Rectangle(float(x0), float(x1), float(y0), float(y1))
    except (TypeError, ValueError) as exc:
        raise LayoutError(f"{where}: {exc}") from None


def layout_from_mapping(doc: Any, source: str, default_name: str = "layout") -> TextureLayout:
    """A layout from a parsed YAML mapping (the file format of :func:`read_layout`)."""
    if not isinstance(doc, dict):
        raise LayoutError(f"{source}: a layout file is a mapping with table and patches")
    unknown = set(doc) - {"name", "table", "background", "friction", "patches"}
    if unknown:
        raise LayoutError(f"{source}: unknown key(s) {', '.join(sorted(unknown))}; known: "
                          "name, table, background, friction, patches")
    if "table" not in doc:
        raise LayoutError(f"{source}: missing table: {{x: [x_min, x_max], y: [y_min, y_max]}}")
    table = _rectangle(doc["table"], f"{source}: table")
    friction = dict(ASSIGNED_FRICTION)
    extra = doc.get("friction") or {}
    if not isinstance(extra, dict):
        raise LayoutError(f"{source}: friction maps texture names to coefficients, got {extra!r}")
    for tex, mu in extra.items():
        if isinstance(mu, bool) or not isinstance(mu, (int, float)):
            raise LayoutError(f"{source}: friction of {tex!r} must be a number, got {mu!r}")
        friction[str(tex)] = float(mu)
    patches = []
    raw = doc.get("patches") or []
    if not isinstance(raw, list):
        raise LayoutError(f"{source}: patches must be a list, got {raw!r}")
    for i, entry in enumerate(raw):
        where = f"{source}: patches[{i}]"
        tex = entry.get("texture") if isinstance(entry, dict) else None
        if not isinstance(tex, str):
            raise LayoutError(f"{where}: needs a texture name, got {entry!r}")
        patches.append(TexturePatch(tex, _rectangle(entry, where)))
    try:
        return TextureLayout(str(doc.get("name", default_name)), table, friction,
                             tuple(patches), str(doc.get("background", BACKGROUND_TEXTURE)))
    except ValueError as exc:
        raise LayoutError(f"{source}: {exc}") from None


def resolve_layout_path(name: str | Path) -> Path:
    """``name`` when it exists; else config/sphero_layouts/<name> of the source tree or the
    installed package (``.yaml`` appended when missing)."""
    path = Path(name)
    if path.exists():
        return path
    candidates = [path.name, f"{path.name}.yaml"]
    dirs = [Path(__file__).resolve().parents[2] / "config" / LAYOUT_DIR]
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory("adnode_ros"))
    except (ImportError, LookupError, ValueError, OSError):  # no ament index / AMENT_PREFIX_PATH
        share = None
    if share is not None:
        dirs.append(share / "config" / LAYOUT_DIR)
    for d in dirs:
        for c in candidates:
            if (d / c).is_file():
                return d / c
    return path


def read_layout(path: str | Path) -> TextureLayout:
    """Read a texture layout YAML (a path, or a name in config/sphero_layouts)::

        name: layout1
        table: {x: [-1.12, 1.12], y: [-0.56, 0.56]}     # playing surface in odom, m
        background: table                               # optional (default table)
        friction: {paper: 0.2}                          # optional overrides of the table
        patches:
          - {texture: paper, x: [0.2, 0.5], y: [-0.3, 0.1]}
    """
    p = resolve_layout_path(path)
    doc = read_yaml(p, "layout file", LayoutError)
    return layout_from_mapping(doc, str(p), default_name=p.stem)
