"""The ``texture_labeler`` node's logic without ROS: the friction coefficient assigned to the
texture under the robot, from its tracked pose and a texture layout file.

On hardware the layout is hand-labelled (the table's rectangle and each paper sheet measured in
odom, ``config/sphero_layouts/*.yaml``); the sim stand-in reads the same file, so the label a
bag carries means the same on both. The label of a pose is the texture under the robot's centre
(``robots.sphero.TextureLayout.friction_at``); off the table the background's.

Stamps never go back on the output (the bag reader rejects decreasing stamps): a pose older than
the newest one labelled (the bridge re-publishing a lock-step step's earlier frames) is skipped,
one with the newest stamp is labelled again (the reader drops the repeat).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adnode_ros.robots.sphero import ENV_FACTOR_LABELS, TextureLayout, read_layout
from adnode_ros.settings import setting


@dataclass(frozen=True)
class TextureLabelerSettings:
    """Settings of ``texture_labeler`` (its ROS parameters)."""

    layout: str = setting("bare_table", "texture layout YAML (a path, or a name in "
                          "config/sphero_layouts: bare_table / all_paper / layout1 / layout2)")

    def __post_init__(self) -> None:
        read_layout(self.layout)  # a LayoutError names the file and the bad entry


@dataclass(frozen=True)
class TextureLabel:
    """The label of one pose: texture name, on-table flag and the env factors [1]."""

    texture: str
    on_table: bool
    env_factors: np.ndarray


class TextureLabeler:
    """Labels poses with the assigned friction of the texture under them."""

    labels = ENV_FACTOR_LABELS

    def __init__(self, settings: TextureLabelerSettings | None = None,
                 layout: TextureLayout | None = None) -> None:
        self.settings = settings or TextureLabelerSettings()
        self.layout = layout if layout is not None else read_layout(self.settings.layout)
        self.latest_ns: int | None = None

    def label_stamped(self, stamp_ns: int, x: float, y: float) -> TextureLabel | None:
        """The label of the pose stamped ``stamp_ns`` (ns), or None for a pose older than the
        newest labelled (see the module docstring); ValueError for a non-finite position."""
        if self.latest_ns is not None and stamp_ns < self.latest_ns:
            return None
        label = self.label(x, y)
        self.latest_ns = int(stamp_ns)
        return label

    def label(self, x: float, y: float) -> TextureLabel:
        """The label at position (x, y) (m, odom); ValueError for a non-finite position."""
        xy = np.array([x, y], dtype=float)
        if not np.all(np.isfinite(xy)):
            raise ValueError(f"pose position must be finite, got ({x}, {y})")
        return TextureLabel(self.layout.texture_at(xy), bool(self.layout.on_table(xy)),
                            np.array([float(self.layout.friction_at(xy))]))
