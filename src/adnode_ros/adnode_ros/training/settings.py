"""Training settings: frozen dataclasses whose defaults are the paper's values (Appendix
"Implementation Details of Dynamics Learning" and "of Baselines"), and two profiles.

``full``  the paper's epochs and batch sizes on this project's (small) data sets (except the
          quadrotor's Phase 2 stages: see ``TrainSettings.for_profile``);
``quick`` a few epochs and a short curriculum, for tests and the fresh-clone check.

Where the paper is silent the value is ours and the field's comment says so.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from adnode_ros.dynamics.config import DECODINGS, KINDS, SOLVERS
from adnode_ros.robots.registry import get_robot

PROFILES = ("full", "quick")
#: Prediction horizon H of each robot (Phase 1 curriculum end, baselines' fixed horizon).
#: The Sphero's (ours; the paper gives none) matches the diff-drive: 20 steps = 1.33 s.
HORIZON = {"diffdrive": 20, "quadrotor": 30, "msd": 20, "sphero": 20}
#: Curriculum horizons of the quick profile (those below H, then H).
QUICK_HORIZONS = (1, 2, 3, 5, 7, 10, 14, 20)


@dataclass(frozen=True)
class Phase1Settings:
    """AD-NODE Phase 1: state net + environment encoder jointly, multi-step rollout MSE on
    normalised states, curriculum over prediction horizons, Adam with an exponential learning
    rate decay from ``lr_start`` to ``lr_end`` over all epochs. Defaults: the quadrotor's."""

    curriculum: tuple[int, ...] = tuple(range(1, 31))
    epochs_per_stage: int = 10
    batch_size: int = 1024
    lr_start: float = 1e-3
    lr_end: float = 1e-4


@dataclass(frozen=True)
class Phase2Settings:
    """AD-NODE Phase 2: state net and g frozen, adaptive module h regresses z = g(e_k) (MSE),
    Adam at a constant rate. Defaults: the quadrotor's."""

    epochs: int = 100
    batch_size: int = 1024
    lr: float = 1e-4


@dataclass(frozen=True)
class MLPPhase1Settings:
    """MLP Phase 1: main net + privileged encoder trained autoregressively with the rollout
    MSE over a fixed ``horizon`` (ours: the robot's H), constant rate."""

    epochs: int = 100
    batch_size: int = 128
    lr: float = 1e-4
    horizon: int = 20


@dataclass(frozen=True)
class MLPPhase2Settings:
    """MLP Phase 2: main net and privileged encoder frozen; a new history encoder regresses
    z = g(e_k) (MSE), as AD-NODE's Phase 2 does. The paper says "the encoder is retrained
    using historical information" and words this baseline's Phase 2 like AD-NODE's; the
    regression target is our reading."""

    epochs: int = 15
    batch_size: int = 128
    lr: float = 5e-5


@dataclass(frozen=True)
class CaDMSettings:
    """CaDM: forward + ``backward_weight`` × backward one-step losses (teacher forced on the
    window's first ``horizon`` transitions, ours), context from the history, held."""

    epochs: int = 30
    batch_size: int = 256
    lr: float = 1e-4
    backward_weight: float = 0.5
    horizon: int = 20


@dataclass(frozen=True)
class MetaSettings:
    """Meta-learning: one-step forward loss (teacher forced over ``horizon`` transitions, ours)
    with z sampled from q(z | history) + ``kl_weight`` × KL(q ‖ N(0, I))."""

    epochs: int = 50
    batch_size: int = 256
    lr: float = 1e-4
    kl_weight: float = 1e-2
    horizon: int = 20


@dataclass(frozen=True)
class TrainSettings:
    """Everything ``train_model`` needs for one kind on one robot.

    Every stage's settings are present; a kind uses its own and those of the stages it builds
    on (adnode_p2: phase1 + phase2; fixed_node: phase1; mlp_p2: mlp_p1 + mlp_p2).
    ``device`` is where training runs (``cpu`` or ``cuda``); ``nz`` and ``solver`` shape the
    model. ``latent_decoding`` is the decoding written into adnode_p2 and mlp_p2 checkpoints
    (dynamics/config.py ``DECODINGS``; both kinds alike): ``nearest`` was chosen on the
    diff-drive validation split and texture-switch windows before any table ran
    (results/differences.md, "Latent decoding"); ``raw`` is the paper's inference.
    """

    robot: str
    kind: str
    profile: str = "full"
    device: str = "cpu"
    nz: int = 8
    solver: str = "euler"
    latent_decoding: str = "nearest"
    phase1: Phase1Settings = field(default_factory=Phase1Settings)
    phase2: Phase2Settings = field(default_factory=Phase2Settings)
    mlp_p1: MLPPhase1Settings = field(default_factory=MLPPhase1Settings)
    mlp_p2: MLPPhase2Settings = field(default_factory=MLPPhase2Settings)
    cadm: CaDMSettings = field(default_factory=CaDMSettings)
    meta: MetaSettings = field(default_factory=MetaSettings)

    def __post_init__(self) -> None:
        get_robot(self.robot)
        if self.kind not in KINDS:
            raise ValueError(f"unknown model kind {self.kind!r}; choose one of {', '.join(KINDS)}")
        if self.profile not in PROFILES:
            raise ValueError(f"unknown profile {self.profile!r}; choose one of "
                             f"{', '.join(PROFILES)}")
        if self.solver not in SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}; choose one of {', '.join(SOLVERS)}")
        if self.latent_decoding not in DECODINGS:
            raise ValueError(f"unknown latent_decoding {self.latent_decoding!r}; choose one of "
                             f"{', '.join(DECODINGS)}")

    @classmethod
    def for_profile(cls, robot: str, kind: str, profile: str = "full",
                    device: str = "cpu") -> TrainSettings:
        """The settings of ``profile`` for ``kind`` on ``robot`` (see module docstring)."""
        base = cls(robot, kind, profile, device)
        h = HORIZON[robot]
        mlp_p2 = MLPPhase2Settings()
        if robot == "quadrotor":
            phase1 = Phase1Settings(tuple(range(1, h + 1)), 10, 1024, 1e-3, 1e-4)
            # Phase 2 (both history encoders, AD-NODE's h and MLP P2's): the paper's
            # diff-drive values (batch 128, lr 1e-3), not its quadrotor ones (batch 1024,
            # lr 1e-4; MLP P2 15 epochs at 5e-5). The paper's quadrotor Phase 2 ran an hour on
            # a GPU, i.e. on far more windows; on our 4510 its values give h about 500 Adam
            # steps and h learns nothing of the wind (decoded d_x vs true: correlation 0.05,
            # MLP P2 0.04, on the validation windows); 100 epochs of batch 128 at 1e-3
            # (~3500 steps, 20 s) give 0.985 (MLP P2 0.97) and 20-step errors near Phase 1's.
            phase2 = Phase2Settings(100, 128, 1e-3)
            mlp_p2 = MLPPhase2Settings(100, 128, 1e-3)
        elif robot == "sphero":
            # ours: the paper's Sphero data are small (~2000 pairs per texture), so batches of
            # 64 give enough updates. Measured on stand-in bags of 1000 pairs per texture
            # (/robot/odom): 10-step position error 1.51x below constant velocity with batch
            # 512, 1.59x with 64, 1.63x with 32 (twice the epochs, twice the time).
            phase1 = Phase1Settings(tuple(range(1, h + 1)), 5, 64, 1e-3, 1e-4)
            phase2 = Phase2Settings(100, 64, 1e-3)
        else:  # diff-drive (paper: lr 1e-3 → 1e-4, batch 512; Phase 2 lr 1e-3, batch 128)
            # epochs per stage (5) and Phase 2 epochs (100) are ours: the paper gives none.
            phase1 = Phase1Settings(tuple(range(1, h + 1)), 5, 512, 1e-3, 1e-4)
            phase2 = Phase2Settings(100, 128, 1e-3)
        full = replace(base, phase1=phase1, phase2=phase2, mlp_p1=MLPPhase1Settings(horizon=h),
                       mlp_p2=mlp_p2, cadm=CaDMSettings(horizon=h), meta=MetaSettings(horizon=h))
        if profile == "full":
            return full
        # quick: about a quarter of the full epochs, horizons roughly doubling up to H.
        quick_curriculum = tuple(sorted({k for k in QUICK_HORIZONS if k < h} | {h}))
        return replace(
            full,
            phase1=replace(full.phase1, curriculum=quick_curriculum, epochs_per_stage=3),
            phase2=replace(full.phase2, epochs=25),
            mlp_p1=replace(full.mlp_p1, epochs=25),
            mlp_p2=replace(full.mlp_p2, epochs=5),
            cadm=replace(full.cadm, epochs=10),
            meta=replace(full.meta, epochs=15))

    def stages(self) -> tuple[str, ...]:
        """Names of the sub-settings this kind trains with, in order."""
        return {"adnode_p1": ("phase1",), "fixed_node": ("phase1",),
                "adnode_p2": ("phase1", "phase2"), "mlp_p1": ("mlp_p1",),
                "mlp_p2": ("mlp_p1", "mlp_p2"), "cadm": ("cadm",), "meta": ("meta",)}[self.kind]

    def window_horizon(self) -> int:
        """The number of future steps the training windows must hold for this kind."""
        need = []
        for stage in self.stages():
            s = getattr(self, stage)
            need.append(max(s.curriculum) if stage == "phase1" else getattr(s, "horizon", 1))
        return max(need)

    def to_dict(self, relevant_only: bool = False) -> dict[str, Any]:
        """Plain dict (JSON-ready); ``relevant_only`` keeps only this kind's stages."""
        d = asdict(self)
        if relevant_only:
            for name in ("phase1", "phase2", "mlp_p1", "mlp_p2", "cadm", "meta"):
                if name not in self.stages():
                    d.pop(name)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainSettings:
        """Inverse of :meth:`to_dict` (e.g. from YAML); missing stages take the defaults of
        ``profile``; unknown keys raise ValueError."""
        known = {f.name: f for f in fields(cls)}
        unknown = set(d) - set(known)
        if unknown:
            raise ValueError(f"unknown training settings keys: {sorted(unknown)}")
        base = cls.for_profile(d["robot"], d["kind"], d.get("profile", "full"),
                               d.get("device", "cpu"))
        changes: dict[str, Any] = {}
        for key, value in d.items():
            current = getattr(base, key)
            if isinstance(value, dict):
                sub_known = {f.name for f in fields(current)}
                bad = set(value) - sub_known
                if bad:
                    raise ValueError(f"unknown keys in training settings {key!r}: {sorted(bad)}")
                value = replace(current, **{k: tuple(v) if isinstance(v, list) else v
                                            for k, v in value.items()})
            changes[key] = value
        return replace(base, **changes)
