"""Settings of the live view (ROS parameters of the ``live_view`` node)."""

from __future__ import annotations

from dataclasses import dataclass

from adnode_ros.robots import ROBOT_NAMES
from adnode_ros.settings import setting

#: The Foxglove WebSocket port Foxglove's app connects to by default.
DEFAULT_PORT = 8765


@dataclass(frozen=True)
class LiveViewSettings:
    """Where the view serves and what it derives from the graph's topics."""

    robot: str = setting("diffdrive", "platform of the graph: diffdrive | sphero | quadrotor "
                         "| msd (the latent's factor labels)")
    host: str = setting("127.0.0.1", "address the Foxglove WebSocket server binds to "
                        "(0.0.0.0: reachable from other hosts)")
    port: int = setting(DEFAULT_PORT, "its TCP port (0: any free one, logged)")
    view_hz: float = setting(10.0, "how often the view takes what has arrived: the newest "
                             "message of each topic (the planner's /diagnostics: the last 10), "
                             "so its cost does not grow with the graph's rates, Hz")
    image_every: int = setting(2, "annotate and send every this many camera frames taken as "
                               "/view/camera (JPEG; 2 at view_hz 10: 5 fps)")
    jpeg_quality: int = setting(80, "JPEG quality of /view/camera, 1..100")
    trail_length: int = setting(500, "odometry poses kept in /view/trail")
    trail_every: int = setting(2, "send /view/trail every this many odometry messages taken")
    tracker_params_file: str = setting(
        "", "camera_blob_tracker params file whose settings find the patches drawn on "
        "/view/camera (empty: the package's config/camera_blob_tracker.yaml)")
    model_path: str = setting("", "checkpoint whose latent support decodes z̃ into the "
                              "nearest training factors on /view/latent (empty: no decoding)")

    def __post_init__(self) -> None:
        if self.robot not in ROBOT_NAMES:
            raise ValueError(f"robot must be one of {', '.join(ROBOT_NAMES)}, got "
                             f"{self.robot!r}")
        if not 0 <= self.port <= 65535:
            raise ValueError(f"port must be in 0..65535, got {self.port}")
        if not 0.0 < self.view_hz <= 1000.0:
            raise ValueError(f"view_hz must be in (0, 1000], got {self.view_hz}")
        if min(self.image_every, self.trail_length, self.trail_every) < 1:
            raise ValueError("image_every, trail_length and trail_every must be >= 1")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in 1..100, got {self.jpeg_quality}")
